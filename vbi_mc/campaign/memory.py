"""How much memory one batch of a campaign needs, counted before anything is allocated.

`vbi_mc.campaign.loader` refuses a campaign whose batch would need more than its limit; the
count follows what a solve holds: the recorded histories and the per-step irregularity arrays
grow with the steps of a passage and the batch, the profiles with their length, and on a
ballasted track the track's state and constant matrices with its DOFs. A worker that solves the
coupled models on rigid track also keeps its last cases' coupling matrices
(`vbi_mc.solve.case_cache`), up to that cache's budget, which is counted with the batch.
"""

from __future__ import annotations

import math

from vbi_mc.campaign.build import PAD
from vbi_mc.campaign.sampling import extremes
from vbi_mc.model.track_structure import TrackStructure
from vbi_mc.solve import DEFAULT_RUN_OUT, case_cache


def batch_memory(camp, train, bridge):
    """Bytes one batch of ``camp.batch_size`` profiles needs, estimated from its sizes.

    The slowest speed and the largest dx give the longest passage; ``train`` is the longest
    of the campaign's trains. The case cache's budget is included where the campaign's solves
    fill it (the coupled models, 2d and 3d, on rigid track; `reused_bytes`).
    """
    speeds = extremes(camp.variables, "speed_kmh")
    dx = extremes(camp.variables, "dx_m")
    v = max(speeds[0], 1.0) / 3.6
    length = train.length + (0.0 if dx is None or math.isnan(dx[1]) else dx[1])
    if camp.second is not None:
        length += train.length
    approach = camp.track.approach_m
    duration = (approach + bridge.length + length) / v + DEFAULT_RUN_OUT
    steps = duration / camp.dt
    tracks = len(bridge.tracks)
    channels = len(camp.points) * (1 + tracks) + len(camp.details)
    if camp.histories:
        channels += len(camp.points) * (2 * (1 + tracks) + 4)
    batch = int(math.ceil(camp.batch_size / PAD) * PAD) if not camp.smooth else 1
    irregular = 0 if camp.smooth else 16          # q, q' per bogie type and track, r'' ...
    per_step = (channels + irregular + 4) * batch * 8.0
    profile_points = 0 if camp.smooth else (approach + bridge.length + length
                                            + v * DEFAULT_RUN_OUT) / camp.track.dx_m
    total = steps * per_step + profile_points * 6 * batch * 8.0 * tracks
    if camp.track.model == "ballasted":
        total += _ballasted_memory(camp, bridge, approach + bridge.length + length
                                   + v * DEFAULT_RUN_OUT, batch)
    return total + reused_bytes(camp)


def reused_bytes(camp):
    """Bytes a worker may keep between batches for this campaign: the case cache's budget when
    its solves couple vehicles to the bridge on rigid track (the only ones that fill it)."""
    coupled = {"2d", "3d"} & set(camp.models)
    return case_cache.budget() if coupled and camp.track.model != "ballasted" else 0


def _ballasted_memory(camp, bridge, reach, batch):
    """The track's state (five arrays over its DOFs and the batch) and its constant matrices
    (the border P = T̂⁻¹C_b over the bridge's modes, the band of T̂⁻¹ about 20 m wide)."""
    st = TrackStructure(**camp.track.structure_parameters())
    per_m = (2 * st.elements_per_bay + 2) / st.sleeper_spacing
    lines = 2 if camp.second is not None else 1
    n_track = lines * per_m * (reach + 2 * st.margin)
    modes = 3 * (bridge.n_elements + 1)
    return n_track * (5 * batch + modes + 20 * per_m) * 8.0


def cache_note(camp):
    """What of a batch's memory is the case cache's, for the message refusing a batch."""
    kept = reused_bytes(camp)
    return (f", {kept / 2**30:.3g} GiB of it the case cache ({case_cache.ENV}=0 turns it off)"
            if kept else "")
