"""The viewer layout sent with a recording: the paper's Figure 6."""

from __future__ import annotations

import rerun.blueprint as rrb

from .entities import IMAGE


def blueprint() -> rrb.Blueprint:
    """The Figure 6 layout: top the 3D scene (targets, camera frustum and path, robot), middle the image
    with the current, desired and true features, bottom errors, error norm and, in tabs, T_S, the joint
    velocities, cond(J), the measurement error and any other series."""
    image_view = rrb.Spatial2DView(origin=IMAGE, name="image")
    plots = rrb.Horizontal(
        rrb.TimeSeriesView(origin="plots/error", name="s - s_d"),
        rrb.TimeSeriesView(origin="plots/error_norm", name="||s - s_d||"),
        rrb.Tabs(
            rrb.TimeSeriesView(origin="plots/T_S", name="T_S"),
            rrb.TimeSeriesView(origin="plots/extra/qdot", name="qdot"),
            rrb.TimeSeriesView(origin="plots/extra/cond_J", name="cond(J)"),
            rrb.TimeSeriesView(origin="plots/measurement_error", name="s - s_true"),
            rrb.TimeSeriesView(
                origin="plots/extra", contents=["+ $origin/**", "- $origin/qdot/**", "- $origin/cond_J"], name="other"
            ),
        ),
    )
    layout = rrb.Vertical(
        rrb.Spatial3DView(origin="world", name="scene"), image_view, plots, row_shares=[3.0, 3.0, 2.0]
    )
    return rrb.Blueprint(layout, collapse_panels=True)
