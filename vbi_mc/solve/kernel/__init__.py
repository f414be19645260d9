"""The compiled coupled step of the rigid-track integrator (numba), in three rooms.

`lanes`: tiles of profiles in registers, the lane helpers and the products built on them;
`step`: one Newmark step of the coupled equations per tile (`run_chunk`); `rows`: what a step
records (full or point recordings, vehicle peaks) and the recording done outside the step.
`stale_cache` keeps numba's disk cache of the three in step with their sources.
"""

from vbi_mc.solve.kernel import stale_cache
from vbi_mc.solve.kernel.lanes import WIDE, WIDTHS, by_tile, compiled, like, tile_major, tile_width
from vbi_mc.solve.kernel.rows import (
    extremes,
    point_rows,
    put_column,
    residual_coefficients,
    residual_mode,
)
from vbi_mc.solve.kernel.step import run_chunk

stale_cache.check(run_chunk)     # before anything loads from the cache

__all__ = ["WIDE", "WIDTHS", "by_tile", "compiled", "extremes", "like", "point_rows", "put_column",
           "residual_coefficients", "residual_mode", "run_chunk", "tile_major", "tile_width"]
