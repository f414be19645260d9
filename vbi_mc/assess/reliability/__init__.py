"""Reliability of a campaign's passages, per design case.

`probabilities`: exceedance probabilities with intervals, β and CoV, pooling by the total
probability theorem, per-year and design-life figures; `extremes`: GEV and Gumbel tails with
return levels and goodness of fit; `tables`: per-case tables that combine both; `subset`:
subset simulation for rare exceedances.
"""

from vbi_mc.assess.reliability.extremes import (
    GOF_LEVEL,
    GOF_SAMPLES,
    MAX_EXTRAPOLATION,
    MIN_FIT,
    RETURN_PERIODS,
    fit_extreme,
    mixed_design,
    return_level,
    tail_fit,
    tail_table,
)
from vbi_mc.assess.reliability.probabilities import (
    DESIGN_COLUMNS,
    POOL_METHODS,
    annual_probability,
    case_table,
    design_columns,
    exceedance,
    limit_targets,
    lognormal_band,
    period_table,
    pool,
    random_input_columns,
    subset_row,
)
from vbi_mc.assess.reliability.tables import limit_table, peak_table, quantity_table

__all__ = ["DESIGN_COLUMNS", "GOF_LEVEL", "GOF_SAMPLES", "MAX_EXTRAPOLATION", "MIN_FIT",
           "POOL_METHODS", "RETURN_PERIODS", "annual_probability", "case_table",
           "design_columns", "exceedance", "fit_extreme", "limit_table", "limit_targets",
           "lognormal_band", "mixed_design", "peak_table", "period_table", "pool",
           "quantity_table", "random_input_columns", "return_level", "subset_row", "tail_fit",
           "tail_table"]
