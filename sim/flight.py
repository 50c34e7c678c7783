"""Fly a pursuit world: the loop that ties world, pursuer, sensors and consumers together."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from algorithms.types import NavdataSample
from sim.ardrone import ArDroneCommand
from sim.pursuit_world import PursuitFrame, PursuitWorld

__all__ = ["FlightLog", "fly"]


@dataclass
class FlightLog:
    """What :func:`fly` keeps: every navdata sample and every frame's truth (no images)."""

    navdata: list[NavdataSample] = field(default_factory=list)
    frames: list[PursuitFrame] = field(default_factory=list)
    commands: list[ArDroneCommand] = field(default_factory=list)
    crashed_at_s: float | None = None


def fly(world: PursuitWorld, pursuer: object, duration_s: float, *,
        on_navdata: Callable[[NavdataSample], None] | None = None,
        on_frame: Callable[[PursuitFrame], None] | None = None,
        progress: Callable[[int, int, str], None] | None = None,
        stop_on_crash: bool = True) -> FlightLog:
    """Fly for ``duration_s``; frames are handed to ``on_frame`` then kept without their image.

    ``pursuer.command(t, drone_position, drone_yaw, drone_velocity, target_world,
    target_velocity)`` gives the command of each firmware step (all true values).
    """
    log = FlightLog()
    steps = round(duration_s * world.params.drone.control_hz)
    report_every = max(1, steps // 100)
    for k in range(steps):
        st = world.last_state
        p_t, v_t = world.target_state_fast()
        cmd = pursuer.command(world.time_s, world.drone_position(),  # type: ignore[attr-defined]
                              st.yaw_rad, st.velocity_world_mps, p_t, v_t)
        sample, frame_due = world.step(cmd)
        log.commands.append(cmd)
        if sample is not None:
            log.navdata.append(sample)
            if on_navdata:
                on_navdata(sample)
        if frame_due:
            fr = world.frame()
            if on_frame:
                on_frame(fr)
            log.frames.append(PursuitFrame(fr.index, fr.t_s, None, fr.sensor_box, fr.truth))
        if world.crashed and log.crashed_at_s is None:
            log.crashed_at_s = world.time_s
            if stop_on_crash:
                break
        if progress and (k % report_every == 0 or k == steps - 1):
            progress(k + 1, steps, "flying")
    return log
