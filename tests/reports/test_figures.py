"""The figures and tables of a run, and of a study."""

import pytest

from onearm.cli.main import main
from onearm.records import read_rows


# -- figures ---------------------------------------------------------------------------------
def test_pi_still_frames_keep_the_forearm_above_the_ground():
    import numpy as np

    from onearm.reports import pose

    geo = pose.arm_geometry()
    servo = np.array([[90.0, 90.0], [150.0, 160.0], [170.0, 175.0]])
    _, _, tip0, _ = pose.arm_points(servo, geo)
    assert tip0[:, 2].min() < -0.005  # the arm alone would go through the ground
    tr = {"time_s": [0.0, 0.1, 0.2], "shoulder_deg": servo[:, 0].tolist(),
          "elbow_deg": servo[:, 1].tolist()}
    s = pose.make_stroke(1, {"kind": "main", "angles_deg": [170.0, 175.0]}, 0, tr, geo)
    for pts in (s.tip, s.elbow, s.shoulder):
        assert pts[:, 2].min() >= -1e-9
    below = tip0[:, 2] < 0
    assert all(s.contact[below]) and not s.contact[0]
    assert all(s.pitch_deg[below] < 0.0) and all(s.pitch_deg[~below] == 0.0)  # nose up
    wheel = np.array([pose.WHEEL[0][0], 0.0, pose.WHEEL[0][1]])
    for i in range(3):  # the rear wheel stays on the ground
        w = pose.rot(wheel, s.yaw_deg[i], s.pitch_deg[i]) + s.chassis[i]
        assert abs(w[2] - float(geo["chassis"][2])) < 1e-9 and abs(w[0] - wheel[0]) < 1e-9


def _captured_figures(monkeypatch):
    from onearm.reports import figures

    figs = {}

    def save(fig, path):
        figs[path.name] = fig
        return path

    monkeypatch.setattr(figures, "_save", save)
    monkeypatch.setattr(figures, "_close", lambda plt: None, raising=False)
    return figs


@pytest.mark.needs("matplotlib", "plots")
def test_crawl_error_axes_have_human_labels_with_units(tmp_path, monkeypatch):
    from onearm.reports.figures import write_figures

    meta = {"config": {"task": "crawl", "robot": "sim", "hidden": 20, "lr": 0.03,
                       "optimizer": "gd", "tolerance": 0.5, "heading_tolerance_deg": 5.0,
                       "required_dx_cm": 4.0},
            "columns": ["generation", "servo1_deg", "servo2_deg", "error_dx_cm",
                        "error_heading_deg", "loss", "dx_cm", "true_dx_cm"]}
    rows = [{"generation": str(g), "servo1_deg": "100", "servo2_deg": "160",
             "error_dx_cm": "0.3", "error_heading_deg": "1", "loss": "0.1", "dx_cm": "3.7",
             "true_dx_cm": "3.6"} for g in (1, 2, 3)]
    figs = _captured_figures(monkeypatch)
    write_figures(meta, rows, tmp_path)
    labels = [ax.get_ylabel() for ax in figs["errors.png"].axes]
    assert labels and not any("_" in lab for lab in labels)
    assert any("(cm)" in lab for lab in labels) and any("(°)" in lab for lab in labels)
    assert "reached" in figs["evolution.png"].axes[0].get_ylabel()


def test_sim_tables_say_the_servo_angle_is_the_reached_one():
    from onearm.reports.run_report import generation_table

    meta = {"config": {"robot": "sim"}, "columns": ["generation", "servo1_deg", "servo2_deg",
                                                      "error_dx_cm", "loss"]}
    row = {"generation": "1", "servo1_deg": "101.1", "servo2_deg": "165", "error_dx_cm": "0.2",
           "loss": "0"}
    head = generation_table(meta, [row]).splitlines()[0]
    assert "Servo 1 reached (°)" in head
    meta["config"]["robot"] = "kinematic"
    assert "Servo 1 (°)" in generation_table(meta, [row]).splitlines()[0]


def test_study_figures_integer_hidden_ticks_and_plain_log_labels(tmp_path, monkeypatch):
    pytest.importorskip("pyarrow")
    import matplotlib
    matplotlib.use("Agg")

    from onearm.studies import report as sr

    s = tmp_path / "s"
    assert main(["sweep", "--hidden", "1:3", "--lr", "0.5,0.8", "--seeds", "2", "--quiet",
                 "--max-generations", "100", "--out", str(s)]) == 0
    saved = _kept_figures(monkeypatch)
    sr.study_report(s, tmp_path / "r")
    hidden_axes = log_axes = 0
    for fig in saved:
        fig.canvas.draw()
        for ax in fig.axes:
            if "hidden" in ax.get_xlabel():
                hidden_axes += 1
                ticks = [t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
                assert all(float(t).is_integer() for t in ticks), ticks
            for axis in (ax.xaxis, ax.yaxis):
                if axis.get_scale() == "log":
                    log_axes += 1
                    texts = [t.get_text() for t in axis.get_ticklabels(which="both")]
                    assert not any("times" in t or "^" in t for t in texts), texts
    assert hidden_axes and log_axes  # both kinds were drawn: the checks above checked them


# -- the story of a crawl run --------------------------------------------------------------
@pytest.fixture(scope="module")
def main_job(tmp_path_factory):
    """The main job's task (``onearm train --task crawl``) with seed 3 and the learner
    before the root search (``--no-root-search``): exploration, generations inside the
    band whose repeats' mean is off centre, a converged one. (The root search makes no
    exploration strokes: its runs are drawn by the same code with fewer kinds.)"""
    pytest.importorskip("matplotlib")
    pytest.importorskip("mujoco")
    from onearm.cli.main import main

    d = tmp_path_factory.mktemp("main") / "r"
    assert main(["train", "--task", "crawl", "--seed", "3", "--no-root-search", "--quiet",
                 "--out", str(d)]) == 0
    return d


def _kept_figures(monkeypatch):
    import matplotlib.figure

    saved = []
    real = matplotlib.figure.Figure.savefig

    def keep(fig, *a, **k):
        saved.append(fig)
        return real(fig, *a, **k)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)
    return saved


def test_the_crawl_figures_draw_every_stroke_and_why_the_run_went_on(main_job, monkeypatch):
    from onearm.reports.records import load_strokes
    from onearm.reports.run_report import report

    saved = _kept_figures(monkeypatch)
    report(main_job)
    evolution, errors = saved
    strokes = load_strokes(main_job)
    kinds = [s["kind"] for g in sorted(strokes) for s in strokes[g]]
    rows = read_rows(main_job)
    # the generations whose own stroke was inside the band and did not end the run
    went_on = [int(r["generation"]) for r in rows[:-1]
               if abs(float(r["error_dx_cm"])) <= 0.5 and abs(float(r["error_heading_deg"])) <= 5]
    assert went_on, "the main job no longer has a stroke in the band that did not end it"
    for fig in (evolution, errors):
        fig.canvas.draw()
        motion = fig.axes[-1]
        drawn = {c.get_label(): len(c.get_offsets()) for c in motion.collections
                 if c.get_label() and not c.get_label().startswith("_")}
        # every stroke of the run, each kind with its own marker and legend entry
        assert drawn["exploration stroke"] == kinds.count("explore")
        assert drawn["confirmation repeat"] == kinds.count("confirm")
        assert drawn["inside the band, did not end the run"] == len(went_on)
        legend = [t.get_text() for t in motion.get_legend().get_texts()]
        assert "exploration stroke" in legend and "confirmation repeat" in legend
        ticks = [t for t in motion.get_xticks() if motion.get_xlim()[0] <= t <= motion.get_xlim()[1]]
        assert ticks and all(float(t).is_integer() for t in ticks), ticks
        for ax in fig.axes:
            assert "(" in ax.get_ylabel() and "_" not in ax.get_ylabel()
        assert "generation" in motion.get_xlabel()
    notes = " ".join(t.get_text() for t in evolution.axes[-1].texts)
    assert f"generation {went_on[0]}: " in notes and "repeat" in notes
    labels = [t.get_text() for t in evolution.axes[-1].get_legend().get_texts()]
    assert "ended: converged" in labels


def test_the_reason_a_stroke_in_the_band_went_on():
    from onearm.reports.figures import not_ended_reason

    cfg = {"task": "crawl", "confirm_strokes": 2, "input_mode": "fixed"}
    tols = {"error_dx_cm": 0.5, "error_heading_deg": 5.0}
    cols = list(tols)
    row = {"dx_cm": "3.6", "error_dx_cm": "0.4", "dheading_deg": "0", "error_heading_deg": "0"}

    def stroke(kind, dx):
        return {"kind": kind, "measured": [dx, 0.0, 0.0]}

    assert not_ended_reason(cfg, row, [stroke("main", 3.6), stroke("confirm", 3.4)], tols,
                            cols) == "repeat 1 outside the band: 3.40 cm"
    why = not_ended_reason(cfg, row, [stroke("main", 3.6), stroke("confirm", 3.6),
                                      stroke("confirm", 3.6)], tols, cols)
    assert why == "the mean of the stroke and its 2 repeats is 0.40 cm off, beyond ±0.25 cm"
    assert not_ended_reason(cfg, row, [stroke("main", 3.6), stroke("confirm", None)], tols,
                            cols) == "a repeat could not be measured"
    outside = {**row, "dx_cm": "3.4", "error_dx_cm": "0.6"}
    assert not_ended_reason(cfg, outside, [stroke("main", 3.4)], tols, cols) is None


def test_frames_have_axis_labels_in_words_with_units(main_job, monkeypatch):
    from onearm.reports.animate import stills

    saved = _kept_figures(monkeypatch)
    stills(main_job)
    (fig,) = saved
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert all(ax.get_xlabel() == "forward position (cm)" for ax in panels)
    assert panels[0].get_ylabel() == "height above the ground (cm)"
    fig.canvas.draw()
    ticks = [t.get_text() for t in panels[0].get_yticklabels()]
    assert "10" in ticks  # the poses are in metres, the ticks in cm
