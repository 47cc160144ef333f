"""Self-contained HTML of the energy-management study (plotly.js inlined once): Table 4, the SOC
trajectories, the engine operating points on the BSFC map, and the paper's Figs. 7-9.
Reads only what :mod:`hevval.ems.study` and :mod:`hevval.ems.maps` computed."""

from __future__ import annotations

import html as _html

import numpy as np

from hevval.ems.study import LABEL, ONLINE

RPM = np.pi / 30.0
COLOURS = {"dp": "#222222", "t_ecms": "#1f77b4", "wl_ecms": "#d62728", "rule": "#2ca02c"}


def _fig_html(fig, first: bool) -> str:
    return fig.to_html(full_html=False, include_plotlyjs=True if first else False)


def table_figure(doc: dict):
    import plotly.graph_objects as go

    keys = ("dp",) + ONLINE
    rows = doc["cycles"] + [{"cycle": "average", "strategies": doc["average"]}]
    cells = [[r["cycle"] for r in rows]]
    for k in keys:
        cells.append([f"{r['strategies'][k]['fuel_l_per_100km']:.2f} ({100 * r['strategies'][k]['relative_to_t_ecms']:+.1f} %)"
                      f"<br>dSOC {r['strategies'][k]['delta_soc']:+.4f}" for r in rows])
    tps = [doc["average"][k]["time_per_step_s"] for k in ONLINE]
    fig = go.Figure(go.Table(header={"values": ["cycle"] + [LABEL[k] for k in keys]},
                             cells={"values": cells, "height": 40}))
    fig.update_layout(title="Table 4: fuel L/100 km, charge-sustaining (relative to T-ECMS); time per step "
                            + ", ".join(f"{LABEL[k]} {1e6 * t:.3f} us" for k, t in zip(ONLINE, tps) if t is not None),
                      height=120 + 45 * len(rows))
    return fig


def soc_figure(study):
    import plotly.graph_objects as go

    fig = go.Figure()
    for k in ("dp",) + ONLINE:
        tr = study.traces[k]
        fig.add_trace(go.Scatter(x=tr["t"], y=tr["soc"], name=LABEL[k], line={"color": COLOURS[k]}))
    fig.update_layout(title=f"SOC, {study.cycle}", xaxis_title="time [s]", yaxis_title="SOC [-]", height=350)
    return fig


def operating_points_figure(study, veh):
    import plotly.graph_objects as go

    e = veh.engine
    w, t = e.fuel_map.x, e.fuel_map.y
    ww, tt = np.meshgrid(w, t, indexing="ij")
    with np.errstate(divide="ignore", invalid="ignore"):
        bsfc = np.where((tt > 0) & (ww > 0), e.fuel_map.z * 3.6e9 / (tt * ww), np.nan)
    tmax = e.full_load(ww)
    bsfc = np.where(tt <= tmax + 1e-9, bsfc, np.nan)
    bsfc = np.where(bsfc < 400, bsfc, np.nan)
    fig = go.Figure(go.Contour(x=w / RPM, y=t, z=bsfc.T, colorscale="Viridis", contours={"showlabels": True},
                               name="BSFC g/kWh", colorbar={"title": "g/kWh"}))
    fig.add_trace(go.Scatter(x=e.full_load.x / RPM, y=e.full_load.y, name="full load", line={"color": "black"}))
    for k in ("dp",) + ONLINE:
        tr = study.traces[k]
        fig.add_trace(go.Scatter(x=tr["engine_speed"] / RPM, y=tr["engine_torque"], mode="markers", name=LABEL[k],
                                 marker={"size": 4, "color": COLOURS[k], "opacity": 0.6}))
    fig.update_layout(title=f"Engine operating points on the BSFC map, {study.cycle} (clutch locked, T_e > 0, 1 Hz)",
                      xaxis_title="engine speed [rpm]", yaxis_title="engine torque [N m]", height=500)
    return fig


def shift_figure(lines):
    import plotly.graph_objects as go

    fig = go.Figure()
    for g in range(lines.regulated_up.shape[0]):
        for arr, name, dash, width in ((lines.regulated_up, "regulated up", "solid", 4),
                                       (lines.regulated_down, "regulated down", "dash", 4),
                                       (lines.ecms_up, "T-ECMS up", "solid", 1.5),
                                       (lines.ecms_down, "T-ECMS down", "dash", 1.5)):
            fig.add_trace(go.Scatter(x=arr[g] * 3.6, y=lines.pedal, name=f"{name} {g + 1}-{g + 2}",
                                     line={"dash": dash, "width": width,
                                           "color": "#1f77b4" if "regulated" in name else "#d62728"}))
    fig.update_layout(title=f"Fig. 7: regulated (thick) and T-ECMS-derived (thin) shift lines, mu {lines.mu}, "
                            f"SOC {lines.soc}", xaxis_title="vehicle speed [km/h]", yaxis_title="accelerator [-]",
                      height=500)
    return fig


def split_figures(w, t_dem, t_mh):
    import plotly.graph_objects as go

    f8, f9 = go.Figure(), go.Figure()
    for mu, y in t_dem.items():
        f8.add_trace(go.Scatter(x=w / RPM, y=y, name=f"mu {mu:g}"))
    for mu, y in t_mh.items():
        f9.add_trace(go.Scatter(x=w / RPM, y=y, name=f"mu {mu:g}"))
    f8.update_layout(title="Fig. 8: EV/HEV threshold T*_dem(mu, w) of WL-ECMS (30)",
                     xaxis_title="input-shaft speed [rpm]", yaxis_title="T*_dem [N m]", height=400)
    f9.update_layout(title="Fig. 9: HEV motor torque T*_m,HEV(mu, w) of WL-ECMS (30)",
                     xaxis_title="input-shaft speed [rpm]", yaxis_title="T*_m,HEV [N m]", height=400)
    return f8, f9


def page(title: str, figures, notes: str = "") -> str:
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{_html.escape(title)}</title></head>"
             f"<body style='font-family:sans-serif;max-width:1100px;margin:auto'><h1>{_html.escape(title)}</h1>"]
    if notes:
        parts.append(f"<p>{_html.escape(notes)}</p>")
    for i, fig in enumerate(figures):
        parts.append(_fig_html(fig, i == 0))
    parts.append("</body></html>")
    return "\n".join(parts)


def maps_page(veh, mu: float = 2.6, soc: float = 0.6) -> str:
    from hevval.ems.maps import shift_lines, split_tables

    f8, f9 = split_figures(*split_tables(veh))
    return page("hevval ems maps: Figs. 7-9", [shift_figure(shift_lines(veh, mu=mu, soc=soc)), f8, f9])


def study_page(studies, doc, veh, mu: float | None = None) -> str:
    from hevval.ems.maps import shift_lines, split_tables

    mu = float(np.mean([s.strategies["t_ecms"]["mu"] for s in studies])) if mu is None else mu
    figs = [table_figure(doc)]
    figs += [soc_figure(s) for s in studies]
    figs += [operating_points_figure(s, veh) for s in studies]
    figs.append(shift_figure(shift_lines(veh, mu=round(mu, 3))))
    figs += list(split_figures(*split_tables(veh)))
    return page("hevval ems compare: DP, T-ECMS, WL-ECMS, rule", figs, doc.get("soc_correction", ""))
