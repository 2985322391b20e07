"""Pictures of one episode (``samuel render DOMAIN PLAN``): a PNG or an animated GIF.

``record_episode`` runs one episode with frozen strengths exactly as ``samuel eval`` runs
it (episode E of ``--seed S`` has seed word ``episode_seeds(S, 0, 0, E + 1, stream=9)[E]``;
the world model and the CPS decision draw from the same xoshiro stream, in the kernel's
order), stepping the domain's compiled ``world_*`` functions from Python and keeping a
copy of ``state`` after the reset and after every step, with the sensor readings taken in
each of those states and the settings chosen.

A *scene* (``SCENES``, one per domain) maps that record to matplotlib artists:
``scene(ax, episode, k, final)`` draws the world as it was in ``episode.states[k]`` and
the track up to it; ``final`` is True for the still picture of the whole episode. Limits
are taken from the whole episode, so every frame of an animation has the same view.

- ``auv``: the mines (every copy of the repeating tile in view; a drifting mine with its
  path so far and, dotted, where it started), the goal and its
  rendezvous circle, the sonar fan (7 cells of 10 degrees, range 200; a cell that reads a
  return is shaded, with a tick at the range it reads) at the current position (in the
  still picture: the last one), and the track, coloured by the episode's outcome;
- ``reach``: the grid, the goal cell and the path;
- ``evasion``, ``dogfight``, ``tracking``: both aircraft's tracks (plane and missile,
  learner and adversary, tracker and prey), with their headings now;
- any other domain with a compiled world model (docs/domains.md): its class's own
  ``scene`` if it has one, else ``scene_readings``, each sensor's reading and each
  control's setting over the decisions.

Formats by extension: ``.png`` (the final frame: the whole track) or ``.gif``
(each state drawn once on the Agg canvas and written by Pillow, as matplotlib's
``PillowWriter`` writes, which draws each frame three times; at most ``MAX_FRAMES``
frames, the steps subsampled evenly, the last frame held; dpi 80).
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from samuel.cps.compile import compile_plans
from samuel.cps.decide import decide
from samuel.cps.evaluate import CPSSettings
from samuel.cps.explain import EVAL_STREAM
from samuel.cps.rng import episode_seeds, episode_states
from samuel.cps.trace import FAILURE, RUNNING, SUCCESS, TIMEOUT
from samuel.domains.base import Domain
from samuel.errors import SamuelError
from samuel.lang.rule import Plan

FORMATS = (".png", ".gif")
MAX_FRAMES = 60
HOLD_FRAMES = 6
"""Extra copies of the last frame at the end of a GIF (within ``MAX_FRAMES``)."""
GIF_DPI = 80
PNG_DPI = 100
FPS = 8

OUTCOME_COLOURS = {SUCCESS: "tab:green", FAILURE: "tab:red", TIMEOUT: "tab:orange",
                   RUNNING: "tab:gray"}


@dataclass
class Episode:
    """One recorded episode: ``states[k]`` is the world after k decisions (0: the reset)."""

    domain: Domain
    params: np.ndarray
    states: np.ndarray
    """float64 (steps + 1, state_size)."""
    readings: np.ndarray
    """int64 (steps + 1, sensors): what the sensors read in ``states[k]`` (the last row,
    after the episode ended, from a copy of the generator, as ``SamuelEnv`` does)."""
    actions: np.ndarray
    """int64 (steps, controls): the setting indices chosen at decision k."""
    status: int
    payoff: float
    seed: int
    episode: int

    @property
    def steps(self) -> int:
        return len(self.actions)

    def outcome(self) -> str:
        """How the episode ended, in the domain's words (``Domain.outcome``)."""
        return self.domain.outcome(self.status)

    def colour(self) -> str:
        return OUTCOME_COLOURS.get(self.status, "tab:gray")


def eval_seed_word(seed: int, episode: int) -> int:
    """The seed word of episode ``episode`` of ``samuel eval --seed seed``."""
    return int(episode_seeds(seed, 0, 0, episode + 1, stream=EVAL_STREAM)[episode])


def record_episode(domain: Domain, plan: Plan, *, seed: int = 0, episode: int = 0,
                   settings: CPSSettings | None = None) -> Episode:
    """Run episode ``episode`` of ``samuel eval --seed seed`` with frozen strengths."""
    if getattr(domain, "episode_loop", "compiled") != "compiled":
        raise SamuelError(f"no renderer for domain {domain.name} (it has no compiled "
                          f"world model to replay)")
    if episode < 0:
        raise SamuelError("--episode must be >= 0")
    settings = settings or CPSSettings()
    mod = importlib.import_module(domain.world_module)
    params = domain.params()
    c = compile_plans([plan.copy()], domain)
    n_s, n_c = len(domain.sensors), len(domain.controls)
    r_max = c.cond.shape[2]
    k_max = max([1, *(ctl.n_settings for ctl in domain.controls)])
    score = np.zeros(max(r_max, 1), dtype=np.int64)
    bids = np.zeros(k_max)
    choice = np.zeros(n_c, dtype=np.int64)
    winners = np.zeros(n_c, dtype=np.int64)
    active_ep = np.zeros((max(r_max, 1), n_c), dtype=np.int64)
    word = np.array([eval_seed_word(seed, episode)], dtype=np.uint64)
    rng = episode_states(word)[0].copy()
    state = np.zeros(domain.state_size, dtype=np.float64)
    readings = np.zeros(n_s, dtype=np.int64)
    mod.world_reset(params, state, rng)
    states, reads, acts = [state.copy()], [], []
    t = 0
    while True:  # the loop of samuel.cps.kernel.run_episodes, one episode
        mod.world_sense(params, state, rng, readings)
        reads.append(readings.copy())
        decide(0, readings, c.cond, c.care, c.bits, c.slot, c.offset, c.act, c.n_settings,
               c.strength, c.n_rules, float(settings.bid_bias), rng, score, bids, choice, winners,
               active_ep, t + 1, c.matched, c.active, False, c.cbits, c.nbits, c.words())
        acts.append(choice.copy())
        t += 1
        st = int(mod.world_step(params, state, choice, rng))
        states.append(state.copy())
        if st != RUNNING:
            break
        if t >= domain.max_steps:
            st = TIMEOUT
            break
    payoff = float(mod.world_payoff(params, state, st))
    mod.world_sense(params, state, rng.copy(), readings)
    reads.append(readings.copy())
    return Episode(domain, params, np.array(states), np.array(reads, dtype=np.int64),
                   np.array(acts, dtype=np.int64).reshape(-1, n_c), st, payoff, seed, episode)


# -- scenes -----------------------------------------------------------------------------------

Scene = Callable[[Any, Episode, int, bool], list]


def _settings_text(ep: Episode, k: int) -> str:
    """The settings chosen at decision k (the move that leads out of state k)."""
    if k >= ep.steps:
        return ""
    return ", ".join(f"{ctl.name} {ctl.settings[int(i)]}"
                     for ctl, i in zip(ep.domain.controls, ep.actions[k], strict=True))


def _caption(ax, ep: Episode, k: int, final: bool) -> list:
    name = ep.domain.name + ep.domain.options_text()
    head = f"{name}, episode {ep.episode} of --seed {ep.seed}" if ep.episode >= 0 \
        else f"{name}, seed word {ep.seed}"  # a SamuelEnv's episode
    if ep.status == RUNNING and k >= ep.steps:  # a SamuelEnv's episode, under way
        tail = f"after {ep.steps} decisions" + (
            f" (last: {_settings_text(ep, ep.steps - 1)})" if ep.steps else "")
    elif final or k >= ep.steps:
        tail = f"{ep.outcome()} after {ep.steps} decisions, payoff {ep.payoff:.4f}"
    else:
        tail = f"decision {k}: {_settings_text(ep, k)}"
    return [ax.set_title(f"{head}\n{tail}", fontsize=9,
                         color=ep.colour() if final or k >= ep.steps else "black")]


def _track(ax, xs, ys, colour, **kw) -> list:
    arts = ax.plot(xs, ys, color=colour, lw=kw.pop("lw", 1.8), **kw)
    return list(arts)


def scene_auv(ax, ep: Episode, k: int, final: bool) -> list:
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.patches import Circle, Wedge

    from samuel.domains import auv as A

    p, s = ep.params, ep.states
    w = p[A.P_FIELD_W]
    n = int(s[0, A.S_N_MINES])
    gx, gy = s[0, A.S_GX], s[0, A.S_GY]
    reach = p[A.P_SONAR_RANGE]
    # one view for every frame: the whole track, the goal, a tile to either side
    x_lo = min(s[:, A.S_X].min(), gx) - max(w, reach)
    x_hi = max(s[:, A.S_X].max(), gx) + max(w, reach)
    y_lo = min(s[:, A.S_Y].min() - reach, -60.0)  # the sonar fan, if it points back
    y_hi = max(s[:, A.S_Y].max() + reach, gy + p[A.P_GOAL_RADIUS] + 40.0)
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(y_lo, y_hi)
    ax.set_aspect("equal")
    ax.set_facecolor("#eef4fa")
    arts: list = []
    cur = s[k]
    r = p[A.P_RADIUS]
    mines = []
    trails = []  # drifting mines: each copy's path so far, shifted with it
    for i in range(n):
        mx, my = cur[A.S_MINES + 2 * i], cur[A.S_MINES + 2 * i + 1]
        path = s[: k + 1, A.S_MINES + 2 * i: A.S_MINES + 2 * i + 2]
        moved = bool(np.any(path != path[0]))
        mx0 = mx - w * math.floor((mx + w / 2.0) / w)  # folded into the tile
        j_lo = math.floor((x_lo - r - mx0) / w)
        j_hi = math.ceil((x_hi + r - mx0) / w)
        for j in range(j_lo, j_hi + 1):
            cx = mx0 + j * w
            if x_lo - r <= cx <= x_hi + r:
                mines.append(Circle((cx, my), r))
                if moved:
                    trails.append(path + np.array([cx - mx, 0.0]))
    if trails:
        lines = LineCollection(trails, colors="#555555", linewidths=0.8, alpha=0.6,
                               zorder=3)
        ax.add_collection(lines)
        arts.append(lines)
        starts = PatchCollection([Circle(tuple(t[0]), r) for t in trails], facecolor="none",
                                 edgecolor="#777777", lw=0.6, ls=":", zorder=3)
        ax.add_collection(starts)
        arts.append(starts)
    coll = PatchCollection(mines, facecolor="#333333", edgecolor="none", alpha=0.8, zorder=3)
    ax.add_collection(coll)
    arts.append(coll)
    if ep.status == FAILURE and (final or k >= ep.steps) and mines:
        centres = np.array([m.center for m in mines])
        hit = centres[np.argmin(np.hypot(centres[:, 0] - cur[A.S_X],
                                         centres[:, 1] - cur[A.S_Y]))]
        arts.append(ax.add_patch(Circle(tuple(hit), 2.2 * r, facecolor="none",
                                        edgecolor="tab:red", lw=1.5, zorder=6)))
    # the tile edges, faintly
    for j in range(math.floor((x_lo + w / 2) / w), math.ceil((x_hi + w / 2) / w) + 1):
        arts.append(ax.axvline(j * w - w / 2.0, color="#9bb0c4", lw=0.5, ls=":", zorder=0))
    arts.append(ax.add_patch(Circle((gx, gy), p[A.P_GOAL_RADIUS], facecolor="#b6e3b6",
                                    edgecolor="tab:green", lw=1.2, zorder=1)))
    arts += ax.plot([gx], [gy], marker="*", color="tab:green", ms=10, zorder=3)
    # the sonar fan at the current position; cell c covers clockwise angles
    # [-35 + 10 c, -25 + 10 c] from the heading (c = 0: asonar1, the leftmost)
    x, y, h = cur[A.S_X], cur[A.S_Y], cur[A.S_HEADING]
    for c in range(A.N_CELLS):
        lo_cw = -35.0 + A.CELL_DEG * c
        theta1, theta2 = h - (lo_cw + A.CELL_DEG), h - lo_cw
        reading = int(ep.readings[k, A.R_SONAR + c])
        seen = reading != A.SONAR_NONE
        arts.append(ax.add_patch(Wedge((x, y), reach, theta1, theta2,
                                       facecolor="#f2c14e" if seen else "#fff3c4",
                                       edgecolor="#c9a227", lw=0.5,
                                       alpha=0.75 if seen else 0.45, zorder=2)))
        if seen:
            d = reading * 10.0
            arts.append(ax.add_patch(Wedge((x, y), d + 3.0, theta1, theta2, width=6.0,
                                           facecolor="#b5651d", edgecolor="none",
                                           zorder=2)))
    colour = ep.colour() if final or k >= ep.steps else "tab:blue"
    arts += _track(ax, s[: k + 1, A.S_X], s[: k + 1, A.S_Y], colour, zorder=4,
                   marker="o", ms=2.2)
    rad = math.radians(h)
    arts.append(ax.annotate("", xy=(x + 40 * math.cos(rad), y + 40 * math.sin(rad)),
                            xytext=(x, y), zorder=5,
                            arrowprops={"arrowstyle": "-|>", "color": colour, "lw": 1.5}))
    arts += ax.plot([s[0, A.S_X]], [s[0, A.S_Y]], marker="s", color="black", ms=5, zorder=5)
    ax.set_xlabel("x")
    ax.set_ylabel("y (up the field)")
    arts += _caption(ax, ep, k, final)
    return arts


def scene_reach(ax, ep: Episode, k: int, final: bool) -> list:
    from matplotlib.patches import Rectangle

    from samuel.domains import reach as R

    size = int(ep.params[R.P_SIZE])
    s = ep.states
    ax.set_xlim(-0.5, size - 0.5)
    ax.set_ylim(size - 0.5, -0.5)  # row 0 (north) at the top
    ax.set_aspect("equal")
    ax.set_xticks(range(size))
    ax.set_yticks(range(size))
    ax.tick_params(labelsize=7)
    arts: list = []
    for i in range(size + 1):
        arts.append(ax.axhline(i - 0.5, color="#cccccc", lw=0.6, zorder=0))
        arts.append(ax.axvline(i - 0.5, color="#cccccc", lw=0.6, zorder=0))
    gx, gy = s[0, R.S_GX], s[0, R.S_GY]
    arts.append(ax.add_patch(Rectangle((gx - 0.5, gy - 0.5), 1, 1, facecolor="#b6e3b6",
                                       edgecolor="tab:green", lw=1.5, zorder=1)))
    colour = ep.colour() if final or k >= ep.steps else "tab:blue"
    xs = s[: k + 1, R.S_AX]
    ys = s[: k + 1, R.S_AY]
    arts += _track(ax, xs, ys, colour, marker="o", ms=3, zorder=3, alpha=0.85)
    arts += ax.plot([xs[0]], [ys[0]], marker="s", color="black", ms=7, zorder=4)
    arts += ax.plot([xs[-1]], [ys[-1]], marker="o", color=colour, ms=10, zorder=4)
    ax.set_xlabel("x (column)")
    ax.set_ylabel("y (row, north at the top)")
    arts += _caption(ax, ep, k, final)
    return arts


def _two_tracks(ax, ep: Episode, k: int, final: bool, a: tuple[int, int, int],
                b: tuple[int, int, int], labels: tuple[str, str]) -> list:
    """Two aircraft (x, y, compass heading indices ``a`` and ``b``): tracks and headings."""
    s = ep.states
    xs = np.concatenate([s[:, a[0]], s[:, b[0]]])
    ys = np.concatenate([s[:, a[1]], s[:, b[1]]])
    span = max(xs.max() - xs.min(), ys.max() - ys.min(), 200.0)
    pad = 0.08 * span
    cx, cy = (xs.max() + xs.min()) / 2.0, (ys.max() + ys.min()) / 2.0
    ax.set_xlim(cx - span / 2 - pad, cx + span / 2 + pad)
    ax.set_ylim(cy - span / 2 - pad, cy + span / 2 + pad)
    ax.set_aspect("equal")
    ax.grid(alpha=0.25)
    arts: list = []
    end = final or k >= ep.steps
    colours = (ep.colour() if end else "tab:blue", "tab:purple")
    arrow = 0.05 * span
    for (ix, iy, ih), label, colour in zip((a, b), labels, colours, strict=True):
        arts += _track(ax, s[: k + 1, ix], s[: k + 1, iy], colour, label=label,
                       marker="o", ms=2.0)
        x, y, hd = s[k, ix], s[k, iy], math.radians(s[k, ih])
        arts.append(ax.annotate("", xy=(x + arrow * math.sin(hd), y + arrow * math.cos(hd)),
                                xytext=(x, y),
                                arrowprops={"arrowstyle": "-|>", "color": colour,
                                            "lw": 1.5}))
        arts += ax.plot([s[0, ix]], [s[0, iy]], marker="s", color=colour, ms=5)
    arts.append(ax.legend(loc="best", fontsize=8))
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    arts += _caption(ax, ep, k, final)
    return arts


def scene_evasion(ax, ep: Episode, k: int, final: bool) -> list:
    from samuel.domains import evasion as E

    return _two_tracks(ax, ep, k, final, (E.S_PX, E.S_PY, E.S_PH), (E.S_MX, E.S_MY, E.S_MH),
                       ("plane", "missile"))


def scene_dogfight(ax, ep: Episode, k: int, final: bool) -> list:
    from samuel.domains import dogfight as D

    return _two_tracks(ax, ep, k, final, (D.S_LX, D.S_LY, D.S_LH), (D.S_AX, D.S_AY, D.S_AH),
                       ("learner", "adversary"))


def scene_tracking(ax, ep: Episode, k: int, final: bool) -> list:
    from samuel.domains import tracking as T

    return _two_tracks(ax, ep, k, final, (T.S_TX, T.S_TY, T.S_TH), (T.S_PX, T.S_PY, T.S_PH),
                       ("tracker", "prey"))


SCENES: dict[str, Scene] = {
    "auv": scene_auv,
    "reach": scene_reach,
    "evasion": scene_evasion,
    "dogfight": scene_dogfight,
    "tracking": scene_tracking,
}
"""Domain name -> scene function."""


def scene_readings(ax, ep: Episode, k: int, final: bool) -> list:
    """Any domain with a compiled world model and no picture of its own: each sensor's
    reading (solid) and each control's setting (dashed) over the decisions, as a share of
    its values, 0 its first and 1 its last."""
    t = np.arange(ep.steps + 1)
    arts: list = []
    for i, sensor in enumerate(ep.domain.sensors):
        top = max(sensor.n_values - 1, 1)
        arts += ax.plot(t[: k + 1], ep.readings[: k + 1, i] / top, lw=1.4, label=sensor.name)
    for i, control in enumerate(ep.domain.controls):
        top = max(control.n_settings - 1, 1)
        if k:
            arts += ax.step(t[:k], ep.actions[:k, i] / top, where="post", ls="--", lw=1.2,
                            label=f"{control.name} (setting)")
    ax.set_xlim(0, max(ep.steps, 1))
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel("decision")
    ax.set_ylabel("reading or setting, share of its values")
    ax.grid(alpha=0.25)
    arts.append(ax.legend(fontsize=7, loc="upper left", ncol=2))
    arts += _caption(ax, ep, k, final)
    return arts


def scene_for(domain: Domain | str) -> Scene:
    """The domain's scene: a built-in one (``SCENES``), the domain's own ``scene`` method
    (a domain of one's own may define one, ``scene(ax, episode, k, final)``), or else
    ``scene_readings``; a domain without a compiled world model has none."""
    name = domain if isinstance(domain, str) else domain.name
    if name in SCENES:
        return SCENES[name]
    if isinstance(domain, str):
        raise SamuelError(f"no renderer for domain {name} (renderers: {', '.join(SCENES)})")
    if getattr(domain, "episode_loop", "compiled") != "compiled":
        raise SamuelError(f"no renderer for domain {name} (it has no compiled world model "
                          "to replay)")
    own = getattr(domain, "scene", None)
    return own if callable(own) else scene_readings


# -- output -----------------------------------------------------------------------------------


def check_output(out: str | Path) -> Path:
    path = Path(out)
    if path.suffix.lower() not in FORMATS:
        raise SamuelError(f"--out {path}: the format follows the extension, which must be "
                          f"one of {', '.join(FORMATS)}")
    return path


def frame_indices(steps: int, max_frames: int = MAX_FRAMES, hold: int = HOLD_FRAMES) -> list:
    """States to draw in an animation: evenly spaced over 0..steps, the last one held."""
    hold = min(hold, max(max_frames - 2, 0))
    n = max(min(steps + 1, max_frames - hold), 1)
    ks = sorted({int(round(v)) for v in np.linspace(0, steps, n)})
    return ks + [steps] * min(hold, max_frames - len(ks))


def _figure():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt, *plt.subplots(figsize=(5.2, 5.4))


def _fit(fig, ax, height: float = 7.0) -> None:
    """Size the figure to the scene's view (equal aspect), so little space is wasted."""
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    ratio = abs(x1 - x0) / max(abs(y1 - y0), 1e-9)
    if ratio < 1.0:  # tall: fixed height
        fig.set_size_inches(min(max(height * ratio + 1.3, 3.6), 9.0), height)
    else:
        fig.set_size_inches(6.0, min(max(6.0 / ratio + 1.0, 3.6), 9.0))


def picture(ep: Episode, k: int | None = None,
            size: tuple[float, float] | None = None) -> np.ndarray:
    """Frame ``k`` (default: the last) of ``ep`` as ``render_episode`` draws it, as a
    uint8 RGB array (height, width, 3): what ``SamuelEnv.render`` returns. ``size``
    (inches, at ``GIF_DPI``) fixes the picture's size instead of fitting it to the view,
    so that every frame of an episode has one shape (video recorders need that)."""
    scene = scene_for(ep.domain)
    plt, fig, ax = _figure()
    try:
        k = ep.steps if k is None else k
        scene(ax, ep, k, k >= ep.steps and ep.status != RUNNING)
        if size is None:
            _fit(fig, ax)
        else:
            fig.set_size_inches(*size)
        fig.tight_layout()
        fig.set_dpi(GIF_DPI)
        fig.canvas.draw()
        return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    finally:
        plt.close(fig)


def render_episode(ep: Episode, out: str | Path) -> Path:
    """Draw ``ep`` to ``out``: PNG (the final frame) or GIF (an animation)."""
    path = check_output(out)
    scene = scene_for(ep.domain)
    plt, fig, ax = _figure()
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        if path.suffix.lower() == ".png":
            scene(ax, ep, ep.steps, True)
            _fit(fig, ax)
            fig.tight_layout()
            fig.savefig(path, dpi=PNG_DPI)
            return path
        try:
            from PIL import Image
        except ImportError:
            raise SamuelError("GIF output needs Pillow (pip install pillow); write a .png "
                              "instead") from None
        frames = frame_indices(ep.steps)
        scene(ax, ep, frames[-1], True)  # the whole episode sets the size and layout
        _fit(fig, ax)
        fig.tight_layout()
        fig.set_dpi(GIF_DPI)
        drawn: dict[int, Image.Image] = {}
        for k in frames:  # each state drawn once (the held last frame too)
            if k not in drawn:
                ax.clear()
                scene(ax, ep, k, k >= ep.steps)
                fig.canvas.draw()
                drawn[k] = Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
        images = [drawn[k] for k in frames]
        images[0].save(path, save_all=True, append_images=images[1:],
                       duration=int(1000 / FPS), loop=0)
        return path
    finally:
        plt.close(fig)


def render(domain: Domain, plan: Plan, out: str | Path, *, seed: int = 0,
           episode: int = 0, settings: CPSSettings | None = None) -> tuple[Path, Episode]:
    """Record episode ``episode`` of ``samuel eval --seed seed`` and draw it to ``out``."""
    check_output(out)
    scene_for(domain)
    ep = record_episode(domain, plan, seed=seed, episode=episode, settings=settings)
    return render_episode(ep, out), ep


__all__ = ["Episode", "SCENES", "eval_seed_word", "frame_indices", "record_episode",
           "render", "render_episode", "scene_for", "scene_readings"]
