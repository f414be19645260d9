"""Any passage of a finished campaign solved again, with every history kept.

A passage is fixed by its case (the row of the case table in ``meta.json``: speed, dx,
parameters, round) and its sample number, from which the seed rule (`vbi_mc.seeds`) draws the
same track profiles; the case's bridge and trains are built as the worker builds them
(`Campaign.build`, `Campaign.profiles`) and solved alone with everything recorded, BLAS on
one thread as in the workers. The histories are not the saved ones to the last bit: measured
on the test campaign's saved history (`tests/test_campaign.py`), deflections, rotations and
stresses agree to 4e-11 of their peak and deck accelerations to 2e-9 (the acceleration is a
small difference of large modal terms, so its rounding shows most). The passage solved alone
and lane 0 of a 16-lane batch give the same 4e-11, so the cause is not the recording of every
channel; where the last bits come from was not found. Subset simulation's passages are drawn from
the standard-normal points of its Markov chains, which the runs table does not hold: they are
refused.
"""

from __future__ import annotations

import pandas as pd
from threadpoolctl import threadpool_limits

from vbi_mc.campaign.worker import track_arguments
from vbi_mc.solve import simulate


def case_row(cases, case_id):
    """The case of ``case_id`` in a case table (a DataFrame or meta.json's dict of lists)."""
    table = pd.DataFrame(cases)
    hit = table[table.case_id == int(case_id)]
    if hit.empty:
        ids = table.case_id.astype(int)
        raise ValueError(f"case {case_id}: not a case of the campaign (case ids "
                         f"{ids.min()}..{ids.max()})")
    return hit.to_dict("records")[0]


def passage(camp, cases, case_id, sample):
    """The full `Response` of one passage (every channel at every node, the vehicles' DOFs).

    Parameters
    ----------
    camp : Campaign
    cases : DataFrame or dict of lists
        The campaign's case table (``meta.json`` ``cases``: every refinement round included).
    case_id, sample : int
    """
    if camp.subset is not None:
        raise ValueError("subset simulation's passages come from the standard-normal points of "
                         "its chains, not from the seed rule: they cannot be regenerated here")
    case = case_row(cases, case_id)
    n = camp.samples_per_case(case)
    if not 0 <= int(sample) < n:
        raise ValueError(f"sample {sample}: case {case_id} has samples 0..{n - 1}")
    bridge, passages = camp.build(case)
    profs = camp.profiles(bridge, passages, int(case_id), [int(sample)], case["model"])
    if profs:
        profs = {k: p[:1] for k, p in profs.items()}       # a batch of one, unpadded
    with threadpool_limits(limits=1):
        return simulate(bridge, passages, model=case["model"], dt=camp.dt, profiles=profs,
                        approach_length=camp.track.approach_m if profs is not None else None,
                        modes=camp.modes, **track_arguments(camp.track))
