"""Pictures: ``samuel plot`` (learning curve of a run folder) and ``samuel render`` (one
episode), and the episode recorder behind the latter."""

from __future__ import annotations

import csv
import importlib
import json
import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from samuel.cli import main
from samuel.cps.evaluate import evaluate
from samuel.cps.explain import EVAL_STREAM
from samuel.cps.rng import episode_seeds
from samuel.domains import make
from samuel.lang.parse import load_plan, parse_plan
from samuel.run.train import LOG_FIELDS
from samuel.viz.render import MAX_FRAMES, SCENES, frame_indices, record_episode

REACH_PLAN = ("IF bearing is [8 .. 2] THEN move is [north]\n\n"
              "IF bearing is [3 .. 4] THEN move is [east]\n\n"
              "IF bearing is [5 .. 6] THEN move is [south]\n\n"
              "IF bearing is [7] THEN move is [west]\n")


def run(capsys, *argv: str) -> tuple[int, str, str]:
    try:
        code = main(list(argv))
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else 1
    out, err = capsys.readouterr()
    return code, out, err


def usage_error(code: int, err: str, *, one_line: bool = True) -> str:
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.splitlines()
    assert lines and lines[0].startswith("samuel: error: "), err
    if one_line:
        assert len(lines) == 1, err
    return lines[0]


def not_blank(img: Image.Image) -> None:
    """More than one colour and some variance in the pixels."""
    a = np.asarray(img.convert("RGB"), dtype=np.float64)
    assert a.var() > 0
    assert len(np.unique(a.reshape(-1, 3), axis=0)) > 1


@pytest.fixture
def run_dir(tmp_path) -> Path:
    """A run folder as 'samuel train' writes it: log.csv (tested every 5th generation)."""
    out = tmp_path / "run"
    out.mkdir()
    with open(out / "log.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(LOG_FIELDS)
        for g in range(12):
            tested = g % 5 == 0 or g == 11
            w.writerow([g, 0.3 + 0.05 * g, 0.1 + 0.03 * g, 0.1 + 0.05 * g, 0.01, 5 + g,
                        0.1 + 0.06 * g if tested else "", 0.2 + 0.05 * g if tested else ""])
    (out / "settings.json").write_text(json.dumps({"domain": "reach", "options": {},
                                                   "learn": {"seed": 3}}))
    return out


@pytest.fixture
def reach_plan(tmp_path) -> Path:
    p = tmp_path / "reach.plan"
    p.write_text(REACH_PLAN)
    return p


def auv_initial() -> Path:
    path = make("auv").initial_plan_path()
    assert path is not None
    return path


# ------------------------------------------------------------------------------- plot


def test_plot_default_png(capsys, run_dir):
    code, out, err = run(capsys, "plot", str(run_dir))
    assert code == 0, err
    path = run_dir / "learning_curve.png"
    assert str(path) in out
    img = Image.open(path)
    assert img.format == "PNG" and img.size == (640, 440)
    not_blank(img)


def test_plot_of_several_runs_compares_them(capsys, run_dir, tmp_path, monkeypatch):
    other = tmp_path / "other"
    other.mkdir()
    (other / "log.csv").write_text((run_dir / "log.csv").read_text())
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "plot", str(run_dir), str(other))
    assert code == 0 and "wrote comparison.png" in out, err
    img = Image.open(tmp_path / "comparison.png")
    assert img.format == "PNG" and img.size == (680, 438)  # a row of legend below
    not_blank(img)
    code, _, err = run(capsys, "plot", str(run_dir), str(tmp_path / "gone"), "--out",
                       "c2.png")
    assert "no such folder" in usage_error(code, err)
    assert not (tmp_path / "c2.png").exists()  # every folder is read before drawing
    code, _, err = run(capsys, "plot", str(run_dir), str(other), "--out", "c.jpg")
    assert "extension" in usage_error(code, err)


def test_plot_notes_a_folder_given_twice_and_runs_of_different_domains(capsys, run_dir,
                                                                        tmp_path,
                                                                        monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "plot", str(run_dir), str(run_dir / "."), "--out", "a.png")
    assert code == 0 and "wrote a.png" in out, err
    assert f"samuel: note: {run_dir} is given twice: its curve is drawn twice" in err
    code, out, err = run(capsys, "plot", str(run_dir), os.path.relpath(run_dir), "--out",
                         "a.png")
    assert f"samuel: note: {os.path.relpath(run_dir)} is given twice (as {run_dir})" in err
    other = tmp_path / "other"
    other.mkdir()
    (other / "log.csv").write_text((run_dir / "log.csv").read_text())
    (other / "settings.json").write_text(json.dumps({"domain": "auv", "learn": {}}))
    code, out, err = run(capsys, "plot", str(run_dir), str(other), "--out", "b.png")
    assert code == 0 and "wrote b.png" in out, err
    assert err.strip() == ("samuel: note: the runs are of different domains (auv, reach): "
                           "their success rates share one axis")
    (other / "settings.json").write_text(json.dumps({"domain": "reach", "learn": {}}))
    code, out, err = run(capsys, "plot", str(run_dir), str(other), "--out", "c.png")
    assert code == 0 and err == "", err  # same domain, two folders: nothing to say


def test_plot_svg(capsys, run_dir, tmp_path):
    out = tmp_path / "pics" / "curve.svg"
    code, _, err = run(capsys, "plot", str(run_dir), "--out", str(out))
    assert code == 0, err
    text = out.read_text()
    assert text.lstrip().startswith("<?xml") and "<svg" in text


def test_plot_matplotlib_reads_it(capsys, run_dir, tmp_path):
    import matplotlib.image as mpimg

    out = tmp_path / "c.png"
    assert run(capsys, "plot", str(run_dir), "--out", str(out))[0] == 0
    a = mpimg.imread(out)
    assert a.shape[:2] == (440, 640) and a.std() > 0


def test_plot_without_log_is_one_line_error(capsys, tmp_path):
    code, _, err = run(capsys, "plot", str(tmp_path))
    assert "log.csv" in usage_error(code, err)
    code, _, err = run(capsys, "plot", str(tmp_path / "nowhere"))
    usage_error(code, err)


def test_plot_bad_log_and_bad_extension(capsys, run_dir, tmp_path):
    code, _, err = run(capsys, "plot", str(run_dir), "--out", str(tmp_path / "c.jpg"))
    assert ".png" in usage_error(code, err)
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "log.csv").write_text("a,b\n1,2\n")
    code, _, err = run(capsys, "plot", str(bad))
    assert "column" in usage_error(code, err)
    (bad / "log.csv").write_text(",".join(LOG_FIELDS) + "\n")
    code, _, err = run(capsys, "plot", str(bad))
    usage_error(code, err)
    (bad / "log.csv").write_bytes(b"\xff\xfe\x00garbage")
    code, _, err = run(capsys, "plot", str(bad))
    assert "not a training log" in usage_error(code, err)
    code, _, err = run(capsys, "plot", str(bad / "log.csv"))
    assert "a file, not a folder" in usage_error(code, err)


def test_plot_skips_non_finite_figures(capsys, tmp_path):
    run_dir = tmp_path / "r"
    run_dir.mkdir()
    header = ",".join(LOG_FIELDS)
    cells = {"generation": "0", "success_rate": "nan", "mean_payoff": "inf",
             "test_success": "-inf"}
    row0 = ",".join(cells.get(k, "") for k in LOG_FIELDS)
    row1 = ",".join({"generation": "1", "success_rate": "0.5", "mean_payoff": "0.4",
                     "test_success": "0.5"}.get(k, "") for k in LOG_FIELDS)
    (run_dir / "log.csv").write_text(f"{header}\n{row0}\n{row1}\n")
    code, out, err = run(capsys, "plot", str(run_dir))
    assert code == 0, err
    assert (run_dir / "learning_curve.png").stat().st_size > 0


@pytest.mark.parametrize("several", [False, True])
def test_plot_of_a_short_run_ticks_whole_generations(capsys, tmp_path, monkeypatch, several):
    """A 3-generation run: matplotlib's own ticks would be 0, 0.25, 0.5, ..."""
    from matplotlib.figure import Figure

    run_dir = tmp_path / "r"
    run_dir.mkdir()
    rows = [",".join({"generation": str(g), "success_rate": "0.5", "mean_payoff": "0.4",
                      "test_success": "0.5"}.get(k, "") for k in LOG_FIELDS)
            for g in range(3)]
    (run_dir / "log.csv").write_text(",".join(LOG_FIELDS) + "\n" + "\n".join(rows) + "\n")
    ticks: list[list[float]] = []
    save = Figure.savefig

    def spy(fig, *args, **kwargs):
        ax = fig.axes[0]
        lo, hi = ax.get_xlim()
        ticks.append([t for t in ax.get_xticks() if lo <= t <= hi])
        return save(fig, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", spy)
    monkeypatch.chdir(tmp_path)
    argv = ["plot", str(run_dir)] + ([str(run_dir), "--out", "c.png"] if several else [])
    code, _, err = run(capsys, *argv)
    assert code == 0, err
    assert len(ticks) == 1 and len(ticks[0]) >= 2, ticks
    assert all(float(t).is_integer() for t in ticks[0]), ticks


@pytest.mark.parametrize("column, value, words", [
    ("generation", "1e20", "not a generation number"),
    ("generation", "2.5", "not a generation number"),
    ("generation", "-1", "not a generation number"),
    ("generation", "", "not a generation number"),
    ("success_rate", "abc", "success_rate 'abc' is not a number"),
    ("test_success", "x", "test_success 'x' is not a number"),
])
def test_plot_damaged_cell_is_one_line_error(capsys, tmp_path, column, value, words):
    run_dir = tmp_path / "r"
    run_dir.mkdir()
    cells = {"generation": "0", "success_rate": "0.5", "mean_payoff": "0.4", column: value}
    row = ",".join(cells.get(k, "") for k in LOG_FIELDS)
    (run_dir / "log.csv").write_text(",".join(LOG_FIELDS) + f"\n{row}\n")
    code, _, err = run(capsys, "plot", str(run_dir))
    line = usage_error(code, err)
    assert "line 2" in line and words in line, line


@pytest.mark.parametrize("generations", [("0", "1", "1"), ("0", "2", "1")])
def test_plot_log_whose_generations_do_not_rise_is_one_line_error(capsys, tmp_path,
                                                                  generations):
    run_dir = tmp_path / "r"
    run_dir.mkdir()
    rows = [",".join({"generation": g, "success_rate": "0.5", "mean_payoff": "0.4"}.get(k, "")
                     for k in LOG_FIELDS) for g in generations]
    (run_dir / "log.csv").write_text(",".join(LOG_FIELDS) + "\n" + "\n".join(rows) + "\n")
    code, _, err = run(capsys, "plot", str(run_dir))
    line = usage_error(code, err)
    assert "line 4" in line and f"after generation {generations[1]}" in line, line
    # the csv reader skips a blank line: the line named is still the file's own
    (run_dir / "log.csv").write_text(",".join(LOG_FIELDS) + "\n" + rows[0] + "\n\n"
                                     + "\n".join(rows[1:]) + "\n")
    code, _, err = run(capsys, "plot", str(run_dir))
    line = usage_error(code, err)
    assert "line 5" in line and f"after generation {generations[1]}" in line, line


# ------------------------------------------------------------------------------- record


def test_record_matches_samuel_eval():
    """Episode E of --seed S is the one 'samuel eval --seed S' runs, draw for draw."""
    dom = make("auv")
    plan = load_plan(auv_initial(), dom, initial_mean=dom.initial_mean())
    seeds = episode_seeds(4, 0, 0, 6, stream=EVAL_STREAM)[None]
    tr = evaluate(dom, [plan], seeds, learn=False, record=True)[0]
    for e in range(6):
        ep = record_episode(dom, plan, seed=4, episode=e)
        assert ep.status == tr.status[e] and ep.steps == tr.steps[e]
        assert ep.payoff == pytest.approx(tr.payoffs[e], abs=0.0)
        assert (ep.readings[:-1] == tr.readings[e, : ep.steps]).all()
        assert (ep.actions == tr.actions[e, : ep.steps]).all()
        assert ep.states.shape == (ep.steps + 1, dom.state_size)


def test_frame_indices():
    for steps in (0, 1, 5, 59, 60, 200):
        ks = frame_indices(steps)
        assert len(ks) <= MAX_FRAMES
        assert ks[0] == 0 and ks[-1] == steps
        assert ks == sorted(ks)


# ------------------------------------------------------------------------------- render


def test_render_auv_png(capsys, tmp_path):
    out = tmp_path / "auv.png"
    code, stdout, err = run(capsys, "render", "auv", str(auv_initial()), "--seed", "1",
                            "--out", str(out))
    assert code == 0, err
    assert "decisions" in stdout
    img = Image.open(out)
    assert img.format == "PNG"
    w, h = img.size
    assert 300 <= w < h <= 1000  # a tall view up the field
    not_blank(img)


def test_render_reach_gif(capsys, tmp_path, reach_plan):
    out = tmp_path / "reach.gif"
    code, _, err = run(capsys, "render", "reach", str(reach_plan), "--episode", "2",
                       "--set", "size=7", "--out", str(out))
    assert code == 0, err
    img = Image.open(out)
    assert img.format == "GIF" and img.size == (480, 560)
    assert 1 < img.n_frames <= MAX_FRAMES
    for i in (0, img.n_frames - 1):
        img.seek(i)
        not_blank(img)


def test_render_default_out_next_to_plan(capsys, reach_plan):
    code, _, err = run(capsys, "render", "reach", str(reach_plan), "--episode", "1")
    assert code == 0, err
    img = Image.open(reach_plan.with_name("reach_episode1.png"))
    assert img.size == (600, 700)
    not_blank(img)


@pytest.mark.parametrize("name", ["evasion", "dogfight", "tracking"])
def test_render_aircraft(capsys, tmp_path, name):
    try:
        make(name)
    except (ImportError, AttributeError) as err:  # pragma: no cover - module not there yet
        pytest.skip(f"domain {name}: {err}")
    plan = tmp_path / "any.plan"
    plan.write_text("IF range is [any-range] THEN turn is ANY\n")
    out = tmp_path / f"{name}.png"
    code, _, err = run(capsys, "render", name, str(plan), "--out", str(out))
    assert code == 0, err
    not_blank(Image.open(out))


def test_every_registered_domain_has_a_scene():
    from samuel import domains

    for name in domains.names():
        module = domains.REGISTRY[name].split(":")[0]
        if importlib.util.find_spec(module) is not None:
            assert name in SCENES


def test_render_errors(capsys, tmp_path, reach_plan):
    code, _, err = run(capsys, "render", "nosuch", str(reach_plan))
    assert "nosuch" in usage_error(code, err)
    bad = tmp_path / "bad.plan"
    bad.write_text("IF bearing is [1 .. 2]\n  AND distance is [0 .. 99]\nTHEN move is [north]\n")
    code, _, err = run(capsys, "render", "reach", str(bad), "--out", str(tmp_path / "x.png"))
    assert str(bad) in usage_error(code, err, one_line=False)
    code, _, err = run(capsys, "render", "reach", str(tmp_path / "missing.plan"),
                       "--out", str(tmp_path / "x.png"))
    usage_error(code, err)
    code, _, err = run(capsys, "render", "reach", str(reach_plan), "--out",
                       str(tmp_path / "x.mp4"))
    assert ".gif" in usage_error(code, err)
    assert not (tmp_path / "x.png").exists()


def test_no_renderer_for_an_unknown_domain():
    from samuel.errors import SamuelError
    from samuel.viz.render import scene_for

    with pytest.raises(SamuelError, match="no renderer for domain gym:CartPole-v1"):
        scene_for("gym:CartPole-v1")
    with pytest.raises(SamuelError, match="no compiled world model to replay"):
        scene_for(make("gym:CartPole-v1"))
    assert scene_for(make("reach")) is SCENES["reach"]


def test_a_domain_of_ones_own_is_drawn_by_its_scene_or_its_readings(tmp_path):
    from samuel.domains.reach import ReachDomain
    from samuel.viz.render import render, scene_for, scene_readings

    class Plain(ReachDomain):
        name = "plain-reach"

    class Drawn(Plain):
        name = "drawn-reach"

        def scene(self, ax, episode, k, final):
            return list(ax.plot(episode.states[: k + 1, 0], episode.states[: k + 1, 1]))

    assert scene_for(Plain()) is scene_readings
    drawn = Drawn()
    assert scene_for(drawn) == drawn.scene
    plan = parse_plan("IF\nTHEN move is ANY\n", drawn)
    for d in (Plain(), drawn):
        for suffix in (".png", ".gif"):
            path, ep = render(d, plan, tmp_path / f"{d.name}{suffix}", seed=1)
            assert path.stat().st_size > 1000 and ep.steps > 0


def test_compared_runs_are_labelled_by_the_path_tails_that_tell_them_apart():
    from samuel.viz.plot import _labels

    assert _labels([Path("t1/runs/run-00"), Path("t2/runs/run-00")]) == \
        ["t1/runs/run-00", "t2/runs/run-00"]
    assert _labels([Path("a/seed1"), Path("a/seed2")]) == ["seed1", "seed2"]


def test_the_learning_curve_marks_the_paper_once_the_curve_reaches_its_generation(
        tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    from samuel.viz.curves import plot_learning_curve

    labels: list[list[str]] = []
    save = Figure.savefig

    def spy(fig, *args, **kwargs):
        labels.append([t.get_text() for t in fig.axes[0].get_legend().get_texts()])
        return save(fig, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", spy)
    runs = [[0.1, 0.5, 0.9], [0.2, 0.6, 0.8]]
    plot_learning_curve([0, 50, 100], runs, tmp_path / "a.png", initial=0.08,
                        paper=(100, 0.96))
    plot_learning_curve([0, 10, 20], runs, tmp_path / "b.png", initial=0.08,
                        paper=(100, 0.96))  # a quick run: no star at 100
    assert "the paper: 96% at generation 100" in labels[0]
    assert "starting plan before learning (8%)" in labels[0]
    assert not any(t.startswith("the paper") for t in labels[1])


def test_the_picture_names_the_options_that_are_not_the_defaults():
    assert make("auv", mines=50, drift=7.0).options_text() == " (mines=50, drift=7)"
    assert make("auv").options_text() == ""
    assert make("reach", size=11).options_text() == " (size=11)"
    gym = make("gym:MountainCarContinuous-v0", **{"env.goal_velocity": 0.1})
    assert gym.options_text() == " (env.goal_velocity=0.1)"  # the environment's own too


def test_a_drifting_mine_is_drawn_with_its_path_from_where_it_started():
    """Each copy of a drifting mine in view gets its path so far, ending at its centre now;
    fixed mines get none."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    from samuel.domains import auv as A
    from samuel.viz.render import scene_auv

    for drift, want in ((0.0, False), (7.0, True)):
        dom = make("auv", drift=drift)
        plan = load_plan(auv_initial(), dom, initial_mean=dom.initial_mean())
        ep = record_episode(dom, plan, seed=1, episode=0)
        fig, ax = plt.subplots()
        k = ep.steps
        scene_auv(ax, ep, k, final=True)
        trails = [c for c in ax.collections if isinstance(c, LineCollection)]
        plt.close(fig)
        assert bool(trails) == want
        if want:
            paths = trails[0].get_segments()
            ends = {(round(p[-1][0], 6), round(p[-1][1], 6)) for p in paths}
            ys_now = {round(ep.states[k, A.S_MINES + 2 * i + 1], 6)
                      for i in range(int(ep.states[0, A.S_N_MINES]))}
            assert all(len(p) == k + 1 for p in paths)
            assert {y for _, y in ends} <= ys_now  # each path ends at a mine as it is now
            starts = {round(p[0][1], 6) for p in paths}
            assert starts != {y for _, y in ends}  # and did move


def _plotted(monkeypatch) -> list:
    """The figures ``samuel plot`` draws, kept open for the test to read."""
    import matplotlib.pyplot as plt

    figures: list = []
    monkeypatch.setattr(plt, "close", lambda fig=None: figures.append(fig))
    return figures


def test_the_learning_curve_names_the_runs_options_and_keeps_its_legend_off_the_curves(
        capsys, run_dir, monkeypatch):
    """The title says the world the run learned in (``reach (size=11)``); the legend is
    below the axes, where neither axis' curves run; a one-generation log still shows a
    point for each series."""
    (run_dir / "settings.json").write_text(json.dumps(
        {"domain": "reach", "options": {"size": 11}, "learn": {"seed": 3}}))
    figures = _plotted(monkeypatch)
    code, _, err = run(capsys, "plot", str(run_dir))
    assert code == 0, err
    ax = figures[-1].axes[0]
    assert ax.get_title() == "reach (size=11), seed 3: best test success 76%"
    box = ax.get_legend().get_window_extent()
    assert box.y1 < ax.get_window_extent().y0  # wholly under the axes
    lines = (run_dir / "log.csv").read_text().splitlines()
    (run_dir / "log.csv").write_text("\n".join(lines[:2]) + "\n")
    code, _, err = run(capsys, "plot", str(run_dir))
    assert code == 0, err
    drawn = [ln for a in figures[-1].axes for ln in a.get_lines()]
    assert len(drawn) == 3 and all(ln.get_marker() not in (None, "None", "") for ln in drawn)


def test_compared_runs_of_one_domain_with_other_options_say_whose_curve(
        capsys, run_dir, tmp_path, monkeypatch):
    other = tmp_path / "other"
    other.mkdir()
    (other / "log.csv").write_text((run_dir / "log.csv").read_text())
    (other / "settings.json").write_text(json.dumps(
        {"domain": "reach", "options": {"size": 11}, "learn": {}}))
    monkeypatch.chdir(tmp_path)
    figures = _plotted(monkeypatch)
    code, _, err = run(capsys, "plot", str(run_dir), str(other), "--out", "c.png")
    assert code == 0
    assert "different options (reach; reach (size=11))" in err
    ax = figures[-1].axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["run [reach] (best test 76%)", "other [reach (size=11)] (best test 76%)"]
    assert ax.get_title().startswith("test success of 2 runs\n")


def test_the_auv_view_holds_a_sonar_fan_that_points_back_past_the_start():
    import matplotlib.pyplot as plt

    from samuel.viz.render import scene_auv

    dom = make("auv")
    plan = parse_plan("IF\nTHEN turn is [30] AND speed is [5]\n", dom)
    ep = record_episode(dom, plan, seed=1, episode=0)
    fig, ax = plt.subplots()
    scene_auv(ax, ep, ep.steps, final=True)
    y_lo = ax.get_ylim()[0]
    plt.close(fig)
    from samuel.domains.auv import S_Y

    assert y_lo <= ep.states[:, S_Y].min() - 200  # the fan's reach below the track
