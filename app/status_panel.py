"""The status box: five fixed lines under the control strip, so nothing below it moves when one changes.

Law, scenario, servo loop and the flags that change what the arm does; tip and RCM error [mm];
simulated time, real-time factor, control rate and resynchronisations; the 1 kHz loop's late steps,
its start-lag percentiles and its longest lag; the fault, the limits acting or the camera's mode.
"""

import html
import math

from telemanip_app.fixed_box import fixed_box

#: Lines of the status box, whatever it says.
STATUS_LINES = 5


def status_html(state, values: dict, engine_note: str | None) -> str:
    """The status box of the session's ``state`` (``values``: the app's values in use).

    Args:
        state: the session's published state (delayed by the robot-to-display link).
        values: the values in use (the servo loop and the clutch are shown from them).
        engine_note: why no simulation runs (the engine restarts), or None.
    """
    if engine_note:  # the last state's numbers would be stale: say so instead of showing them
        lines = [
            f"<b style='color:#c00'>{html.escape(engine_note)}</b>",
            "no simulation is running: the figures come back with the new engine",
            "&nbsp;",
            "&nbsp;",
            "&nbsp;",
        ]
        return fixed_box("<br>".join(lines), lines=STATUS_LINES)
    snap, stats = state.snapshot, state.stats
    # the states that change what the arm does, short, so the line fits with all of them on
    flags = [
        name
        for name, on in (
            ("HOLD", state.held),
            ("PAUSED", not stats.running),
            ("REC", state.recording),
            ("CLUTCH", values["clutch"]),
        )
        if on
    ]
    alarm = " · <b style='color:#c00'>RCM alarm</b>" if state.rcm_alarm else ""
    lines = [
        f"<b>{html.escape(snap.controller)}</b> · {html.escape(state.scenario)} · "
        f"{html.escape(str(values['servo']))}" + (f" · <b>{' '.join(flags)}</b>" if flags else ""),
        f"tip error <b>{1e3 * snap.tip_error:.3f} mm</b> · RCM error <b>{1e3 * snap.rcm_error:.3f} mm</b>{alarm}",
        f"sim time {snap.t:.2f} s · real-time factor {stats.real_time_factor:.2f} · "
        f"{stats.control_rate_hz:.0f} Hz · resyncs {stats.resyncs}",
        f"late {100 * stats.late_fraction:.2f} % · "
        f"lag p50/p99/p99.9 {lags_text(stats.lag_percentiles_ms)} ms · max {stats.max_lag_ms:.1f} ms",
    ]
    camera = "<b>camera on auto</b> · " if state.camera_mode == "auto" else ""
    if state.fault:
        lines.append(f"<b style='color:#c00'>FAULT</b> {html.escape(state.fault)}")
    elif state.limits_acted:
        lines.append(camera + "limits acting: " + html.escape(", ".join(sorted(set(state.limits_acted)))))
    else:
        lines.append(camera.removesuffix(" · ") or "&nbsp;")
    return fixed_box("<br>".join(lines), lines=STATUS_LINES)


def lags_text(percentiles: tuple[float, ...]) -> str:
    """Start-lag percentiles [ms] as ``a/b/c``, a dash for one not measured yet (headless steps have no lag).

    Two decimals below 10 ms, none above (the histogram's bins are 12 % wide), so the line
    fits the panel's width whatever the lags.
    """
    return "/".join("-" if math.isnan(lag) else f"{lag:.2f}" if lag < 10.0 else f"{lag:.0f}" for lag in percentiles)
