"""Live uPlot charts of the last 10 s: tip and RCM error, joint errors, torques with limits, adaptive norms."""

import numpy as np
import viser
import viser.uplot as uplot

from telemanip.sim import History

#: Points per chart and series sent to the browser.
PLOT_POINTS = 250

JOINT_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b")


def _series(label: str, color: str, dash: bool = False) -> uplot.Series:
    series: dict = {"label": label, "stroke": color, "width": 1.5}
    if dash:
        series["dash"] = (6.0, 4.0)
    return series  # type: ignore[return-value]


class LivePlots:
    """Five charts fed from the session's :class:`History`, updated at 10-20 Hz.

    Args:
        server: the viser server.
        torque_limit: per-joint drive limits [N m], drawn dashed.
    """

    def __init__(self, server: viser.ViserServer, torque_limit: np.ndarray) -> None:
        self.torque_limit = np.asarray(torque_limit, float)
        empty = np.zeros(2)
        time_axis: uplot.Series = {"label": "t [s]"}  # type: ignore[assignment]

        def add(title: str, series: list) -> viser.GuiUplotHandle:
            return server.gui.add_uplot(
                data=tuple(empty for _ in range(len(series) + 1)),
                series=(time_axis, *series),
                title=title,
                aspect=2.0,
                scales={"x": {"time": False, "auto": True}, "y": {"auto": True}},
            )

        with server.gui.add_folder("Live plots (last 10 s)"):
            self.errors = add(
                "Tip and RCM error [mm]", [_series("tip [mm]", "#1f77b4"), _series("RCM [mm]", "#d62728")]
            )
            self.joints = add(
                "Joint error q_d - q [rad]", [_series(f"e{j + 1} [rad]", JOINT_COLORS[j]) for j in range(6)]
            )
            self.torque_big = add(
                "Torque joints 1-3 [N m], dashed: limits",
                [_series(f"tau{j + 1} [N m]", JOINT_COLORS[j]) for j in range(3)]
                + [_series(f"limit{j + 1} [N m]", JOINT_COLORS[j], dash=True) for j in range(3)],
            )
            self.torque_small = add(
                "Torque joints 4-6 [N m], dashed: limits",
                [_series(f"tau{j + 1} [N m]", JOINT_COLORS[j]) for j in range(3, 6)]
                + [_series(f"limit{j + 1} [N m]", JOINT_COLORS[j], dash=True) for j in range(3, 6)],
            )
            self.adaptive = add(
                "Adaptive parameter norm per joint", [_series(f"|theta{j + 1}|", JOINT_COLORS[j]) for j in range(6)]
            )

    def update(self, history: History) -> None:
        """Push the history's current window to the charts, thinned to at most :data:`PLOT_POINTS` points.

        A software-rendered browser redraws every chart on each update; 1000 points x 5 charts
        at 10 Hz took a third of its frame budget, 250 points do not.
        """
        t, data = history.snapshot()
        if len(t) < 2:
            return
        stride = max(1, -(-len(t) // PLOT_POINTS))
        t = t[::stride]
        data = {name: values[::stride] for name, values in data.items()}
        ones = np.ones_like(t)
        self.errors.data = (t, data["tip_error_mm"][:, 0], data["rcm_error_mm"][:, 0])
        e, tau, norm = data["joint_error_rad"], data["torque_Nm"], data["adaptive_norm"]
        self.joints.data = (t, *(e[:, j] for j in range(6)))
        self.torque_big.data = (t, *(tau[:, j] for j in range(3)), *(self.torque_limit[j] * ones for j in range(3)))
        self.torque_small.data = (
            t,
            *(tau[:, j] for j in range(3, 6)),
            *(self.torque_limit[j] * ones for j in range(3, 6)),
        )
        # uPlot needs numbers: a law without adaptive parameters shows zeros
        self.adaptive.data = (t, *(np.nan_to_num(norm[:, j]) for j in range(6)))
