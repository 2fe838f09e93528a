"""What a simulated participant's results look like, per preset, system and task: the
paper's figures (shared/paper/point-and-go.tex, Tables I and II; its Likert results
in words, Fig. 5's plots being absent from the .tex), and where the paper gives none,
an estimate that says so.

A demo study draws its trials and answers around these means, so that its results
page tells the paper's story (Point and Go faster, fewer pauses and mode switches,
less workload, better rated) without copying the paper's numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

PAPER_PARTICIPANTS = 11
"""The paper's studies had 11 participants: its standard errors are over 11 means."""

ABLATION_PAUSES_PER_S = 0.35
"""Pauses per second of trial in the ablation studies, which the paper does not report:
the user study's rate (PnG 31.2 pauses in 76.8 s, Cartesian 52.7 in 111.9 s: 0.41-0.47/s),
a little lower for the single-motion ablation tasks."""


@dataclass(frozen=True)
class Condition:
    """One system in one task: the mean over the paper's participants and its standard error."""

    time_s: float
    """Mean completion time [s]."""
    time_se_s: float
    """Its standard error [s]."""
    mode_switches: float
    """Mean mode switches per trial (0 where the system has one mode in the task)."""
    pauses: float
    """Mean pauses per trial (a neutral stick for at least the pause threshold)."""
    raw_tlx: float | None = None
    """Mean raw NASA-TLX, 0-100 (None: the preset asks no TLX)."""

    @property
    def time_cv(self) -> float:
        """Between-participant coefficient of variation of the mean time (SE * sqrt(n) / mean)."""
        return self.time_se_s * PAPER_PARTICIPANTS**0.5 / self.time_s


def _ablation(time_s: float, time_se_s: float, mode_switches: float = 0.0) -> Condition:
    return Condition(time_s, time_se_s, mode_switches, round(ABLATION_PAUSES_PER_S * time_s, 1))


# Table II (user study): completion time, raw TLX, mode switches, pauses per system and
# task. SCL's mode switches and pauses are not reported (it has no modes); its pauses are
# estimated at the Cartesian rate. SCL is not implemented yet (issue 11): its rows wait.
USER_STUDY: dict[tuple[str, str], Condition] = {
    ("png", "banana"): Condition(62.9, 6.5, 4.1, 25.1, 43.5),
    ("cartesian", "banana"): Condition(106.9, 9.8, 9.5, 46.4, 51.5),
    ("scl", "banana"): Condition(51.2, 3.8, 0.0, 22.2, 43.7),
    ("png", "cereal"): Condition(107.0, 10.6, 14.6, 44.5, 51.3),
    ("cartesian", "cereal"): Condition(135.9, 9.3, 17.1, 71.4, 55.5),
    ("scl", "cereal"): Condition(145.8, 14.6, 0.0, 76.6, 64.5),
    ("png", "cabinet"): Condition(60.4, 2.4, 3.5, 23.9, 42.8),
    ("cartesian", "cabinet"): Condition(93.0, 9.1, 6.7, 40.2, 49.3),
    ("scl", "cabinet"): Condition(183.5, 14.6, 0.0, 79.3, 63.3),
}

# Table I (ablations): time only. Rotation: every system has the rotation mode alone
# (no switches). Translation: png has the translation mode alone; Cartesian switches
# now and then (estimated: 1.5 a trial, not reported).
ROTATION_STUDY: dict[tuple[str, str], Condition] = {
    ("png", "rotation"): _ablation(4.51, 0.25),
    ("png-vel", "rotation"): _ablation(5.93, 0.38),
    ("cartesian", "rotation"): _ablation(10.06, 0.83),
}
TRANSLATION_STUDY: dict[tuple[str, str], Condition] = {
    ("png", "translation"): _ablation(12.45, 0.62),
    ("cartesian", "translation"): _ablation(33.56, 2.47, mode_switches=1.5),
}

CONDITIONS: dict[str, dict[tuple[str, str], Condition]] = {
    "paper-user-study": USER_STUDY,
    "paper-rotation-study": ROTATION_STUDY,
    "paper-translation-study": TRANSLATION_STUDY,
}
"""Preset name -> (system, task) -> Condition: the presets a demo study can be made of."""

LIKERT_MEANS: dict[str, dict[str, float]] = {
    "png": {"control": 6.1, "intuitive": 6.0, "undo": 5.4, "precise": 6.0, "prefer": 6.2},
    "png-vel": {"control": 5.4, "intuitive": 5.5, "undo": 5.2, "precise": 5.2, "prefer": 5.3},
    "cartesian": {"control": 4.5, "intuitive": 4.4, "undo": 5.0, "precise": 4.5, "prefer": 4.0},
    "scl": {"control": 4.2, "intuitive": 4.3, "undo": 4.0, "precise": 4.0, "prefer": 3.8},
}
"""Mean 7-point ratings per system: this project's estimates, not read from Fig. 5 (the
.tex holds its caption, not its radar plots). They follow the paper's Results in words:
PnG significantly above Cartesian on preference, control, intuitiveness and precision
("superior ratings in all categories except for undo-ability"), above SCL on all five;
PnG about 6 and the rest of the scale placed by this project. The rotation study asks
no Likert items: png-vel's row serves only a demo study of a preset that would."""

PREFERENCE_WEIGHTS: dict[str, float] = {"png": 6.0, "png-vel": 4.0, "cartesian": 1.0, "scl": 1.0}
"""How often each system is ranked first (Table I, rotation: 6/11 position control,
4/11 velocity control, 1/11 Cartesian; translation: 11/11 PnG, weighted so here)."""

PRACTICE_SLOWER = 1.25
"""A practice trial takes this much longer than a recorded one (an estimate: the paper
reports recorded trials only)."""

FREE_PRACTICE_S = (20.0, 75.0)
"""A tutorial's free practice lasts from ... to ... [s] (an estimate: not reported)."""
