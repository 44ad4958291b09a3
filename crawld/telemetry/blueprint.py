"""Default Rerun viewer layout for a crawld recording (rerun-sdk 0.41 blueprint API).

Left: the NAO in 3D over its torso path, and the four cells' x–y phase portraits (paper Fig 3).
Middle: the cells' x and y over time (Fig 7), torso pitch and roll over time and pitch versus
roll (Fig 9). Right: target versus measured angle of the main joints, speed/turn commands,
loop timing, the joints' temperatures and the event log. Entity paths are the ones crawld.telemetry.stream writes.
"""

from __future__ import annotations

import rerun.blueprint as rrb

from crawld.core.gaits import LIMBS

# Joints shown target-vs-measured (both sides in one plot each).
MAIN_JOINTS = ("ShoulderPitch", "HipPitch", "ElbowRoll", "HipRoll")
TIMELINES = ("sim_time", "tick")


def _trailing(seconds: float, rate_hz: float) -> list[rrb.VisibleTimeRange]:
    """The last `seconds` up to the time cursor, on both timelines."""
    now = rrb.TimeRangeBoundary.cursor_relative()
    return [
        rrb.VisibleTimeRange("sim_time", start=rrb.TimeRangeBoundary.cursor_relative(
            seconds=-seconds), end=now),
        rrb.VisibleTimeRange("tick", start=rrb.TimeRangeBoundary.cursor_relative(
            seq=-int(seconds * rate_hz)), end=now),
    ]


def _history() -> rrb.VisibleTimeRanges:
    """Everything up to the time cursor (the torso's path so far)."""
    return rrb.VisibleTimeRanges([
        rrb.VisibleTimeRange(tl, start=rrb.TimeRangeBoundary.infinite(),
                             end=rrb.TimeRangeBoundary.cursor_relative())
        for tl in TIMELINES
    ])


def build(cfg, hidden: tuple[str, ...] = (), rate_hz: float = 100.0) -> rrb.Blueprint:
    """The default blueprint. cfg: TelemetryConfig (trail_s, window_s); hidden: entity paths
    not drawn in 3D (the URDF's collision shapes); rate_hz converts seconds to ticks."""
    trail = _trailing(cfg.trail_s, rate_hz)
    window = _trailing(cfg.window_s, rate_hz)
    overrides = {p: rrb.EntityBehavior(visible=False) for p in hidden}
    overrides["/world/torso"] = _history()
    nao = rrb.Spatial3DView(name="NAO", origin="/", contents=["+ /robot/**", "+ /world/**"],
                            overrides=overrides)
    phase = rrb.Horizontal(*[
        rrb.Spatial2DView(name=f"{limb} x–y", origin=f"/cpg/phase/{limb}", time_ranges=trail,
                          visual_bounds=rrb.VisualBounds2D(x_range=[-1.6, 1.6], y_range=[-1.6, 1.6]))
        for limb in LIMBS
    ])
    cpg = rrb.Vertical(
        rrb.TimeSeriesView(name="CPG x (Fig 7)", origin="/cpg/x", time_ranges=window),
        rrb.TimeSeriesView(name="CPG y (Fig 7)", origin="/cpg/y", time_ranges=window),
        rrb.TimeSeriesView(name="Torso pitch, roll (deg, Fig 9)",
                           contents=["+ /torso/pitch", "+ /torso/roll"], time_ranges=window),
        rrb.Spatial2DView(name="Pitch vs roll (deg, Fig 9)", origin="/torso/pitch_roll",
                          time_ranges=trail),
    )
    joints = [
        rrb.TimeSeriesView(name=f"{j} target/measured (rad)",
                           contents=[f"+ /joints/L{j}", f"+ /joints/R{j}"], time_ranges=window)
        for j in MAIN_JOINTS
    ]
    side = rrb.Vertical(
        *joints,
        rrb.TimeSeriesView(name="Speed, turn: command and ramped", origin="/cmd", time_ranges=window),
        rrb.TimeSeriesView(name="Heading (deg) and yaw rate (°/s): set-point vs gyro",
                           origin="/steering", time_ranges=window),
        rrb.TimeSeriesView(name="Loop jitter, compute (µs)", origin="/loop", time_ranges=window),
        # the whole run, not a window: heat builds over minutes (crawld/core/protect.py)
        rrb.TimeSeriesView(name="Joint temperature (°C)", origin="/health/temperature"),
        rrb.TextLogView(name="Events", origin="/events"),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(nao, phase, row_shares=[3, 1]),
            cpg,
            side,
            column_shares=[3, 2, 2],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline="sim_time", state="expanded", play_state="following"),
    )
