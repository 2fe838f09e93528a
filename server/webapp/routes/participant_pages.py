"""The participant's pages: /p/{token} shows the current step (web/templates/participant/),
whose script posts to the participant's JSON API and reloads into the next one.

Blind like the API: the pages name systems by their labels only. The real name
picks the tutorial's words and its frames picture on the server; the picture is
served under a neutral address (/p/{token}/tutorial.png).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from fastapi import APIRouter, Request, status
from fastapi.responses import FileResponse, HTMLResponse, PlainTextResponse, Response
from fastapi.templating import Jinja2Templates
from sqlmodel import Session

from controllers import SYSTEMS
from server.trials.runner import TrialRunner
from server.webapp.control_keys import control_keys
from server.webapp.deps import DatabaseDep, TrialsDep
from server.webapp.routes.pages import JOYSTICK_PRESETS
from server.webapp.routes.participant_api import describe_task, trial_urls
from study.participants import progress
from study.participants.participant_state import study_of
from study.protocol.duration import preset_duration, rounded_minutes
from study.protocol.flow import Step
from study.protocol.presets import Preset
from study.protocol.questionnaires import (
    AGES,
    DEMOGRAPHICS,
    LIKERT_ITEMS,
    LIKERT_POINTS,
    TLX_MARKS,
    TLX_SUBSCALES,
)
from study.storage.tables import Participant, Study
from web import STATIC_DIR, TEMPLATES_DIR

router = APIRouter(tags=["participant pages"])
templates = Jinja2Templates(directory=TEMPLATES_DIR)

TUTORIAL_PICTURES = STATIC_DIR / "tutorial"
"""One frames picture per system, <system>.png (scenes' render of the control frames)."""


MODE_KEYS = "{mode}"
"""Where a guide's line names the participant's own mode keys (the tutorial writes them in)."""


@dataclass(frozen=True)
class ModeGuide:
    """What a system's mode does, in words for participants (docs/control.md), never its name."""

    lines: tuple[str, ...]
    """What the stick does in this mode (:data:`MODE_KEYS` in a line: the participant's mode keys)."""
    switching: tuple[str, ...] = ()
    """Said first where the mode key switches to and from this mode."""
    alone: tuple[str, ...] = ()
    """Said first instead where this is the only mode (the mode key does nothing)."""
    caption: str = ""
    """What the frames picture shows of this mode."""
    heading: str = ""
    """The mode's heading on the tutorial page (default: "<Mode> mode"); a system with
    one mode of its own names it so that the heading does not name the system."""


POINT_AND_GO_TRANSLATION = ModeGuide(
    lines=(
        "Tilt forward or back: the gripper goes forward or back the way it points, level with the table.",
        "Tilt left or right: the gripper sweeps, turning about the wrist, so the way it points turns too.",
        "Twist the stick: the gripper goes up (twist left) or down (twist right).",
    ),
    caption="Blue: the way the gripper points along the table, where forward goes. Green: the upright "
    "line through the wrist that a sideways tilt sweeps the gripper around.",
)
POINT_AND_GO_CAPTION = "Red: the gripper's level sideways axis, which a forward tilt tips it about."
CUES_CAPTION = (
    "In the view, a thin dark line drops from the gripper to whatever is below it and ends in a dark "
    "spot: the gripper is right above that spot. A light blue line joins the fingers, the way they "
    "close; it turns yellow and thicker when something is between them."
)
"""The view's cues (server/live/cue_nodes.py), the same for every system."""
GUIDES: dict[str, dict[str, ModeGuide]] = {
    "png": {
        "translation": POINT_AND_GO_TRANSLATION,
        "rotation": ModeGuide(
            lines=(
                "Tilt: the gripper tips as far as you tilt, up to an eighth of a turn (45°) from "
                "home; let go of the stick and it goes back home.",
                "Twist: the gripper rolls about the way it points.",
            ),
            switching=(
                "Entering rotation mode remembers how the gripper is held: that is home.",
                f"To keep a tip, press {MODE_KEYS} while still holding the tilt; then let go. Leaving "
                "rotation mode that way keeps the new way the gripper is held; enter again to tip further.",
            ),
            alone=("Home is how the gripper is held at the start.",),
            caption=POINT_AND_GO_CAPTION,
        ),
    },
    "png-vel": {
        "translation": POINT_AND_GO_TRANSLATION,
        "rotation": ModeGuide(
            lines=(
                "Tilt: the gripper keeps tipping while you tilt, faster the further you tilt; "
                "let go of the stick and it stays where it is.",
                "Twist: the gripper rolls about the way it points.",
            ),
            caption=POINT_AND_GO_CAPTION,
        ),
    },
    "scl": {
        "scl": ModeGuide(
            lines=(
                "Tilt the stick: the whole arm moves, and how far you tilt sets how fast.",
                "Which way each tilt moves the gripper depends on where the arm is: it changes as "
                "the arm moves.",
                "Twisting the stick does nothing.",
            ),
            heading="The stick",
        ),
    },
    "cartesian": {
        "translation": ModeGuide(
            lines=(
                "Tilt forward or back: the gripper moves away from you or toward you.",
                "Tilt left or right: the gripper moves to your left or right.",
                "Twist the stick: the gripper goes up (twist left) or down (twist right).",
                "The gripper keeps the way it is held while it moves.",
            ),
        ),
        "rotation": ModeGuide(
            lines=(
                "The gripper turns about its own axes (the picture) and stays where it is:",
                "tilt forward or back, or left or right, to tip it; twist to roll it.",
            ),
            caption="The gripper's own axes, red, green and blue: it turns about them, so the same "
            "tilt turns it differently when it is held differently.",
        ),
    },
}


def _guide(system: str, modes: list[str]) -> tuple[dict[str, tuple[str, ...]], dict[str, str], str]:
    """The words for each of ``modes`` of ``system``, its heading, and the picture's caption for them."""
    guides = {mode: GUIDES[system][mode] for mode in modes if mode in GUIDES.get(system, {})}
    lines = {
        mode: (guide.switching if len(modes) > 1 else guide.alone) + guide.lines
        for mode, guide in guides.items()
    }
    headings = {mode: guide.heading or f"{mode.capitalize()} mode" for mode, guide in guides.items()}
    return lines, headings, " ".join(guide.caption for guide in guides.values() if guide.caption)


NOT_VALID_HEADING = "This link is not valid"
NOT_VALID_MESSAGE = (
    "This link does not open the study now: it was not copied whole, or the part in the study "
    "it was for has ended. Check that you copied the whole link (a mail program sometimes "
    "breaks a long link in two), or ask the experimenter."
)
"""Said of a wrong link and of a withdrawn or excluded participant's alike (one page: no
answer tells the two apart, study.participants.participant_state.participant_by_link)."""

LEFT_HEADING = "Your part in this study has ended"
NOT_OPEN_HEADING = "This study is not open yet"
NOT_OPEN_MESSAGE = (
    "The experimenter has still to give the contact details that the consent page names. "
    "Nothing has been recorded. Try your link again later."
)

TEMPLATES = {"tlx": "ratings", "likert": "ratings"}
"""Step kinds whose page is another kind's template (web/templates/participant/)."""

ORDINALS = ("first", "second", "third", "fourth", "fifth", "sixth")
"""A reminder on the final steps: System A is the first system the participant used (study.protocol.flow)."""
PLACES = ("1st (best)", "2nd", "3rd", "4th", "5th", "6th")


def _heading(view: dict[str, Any]) -> str:
    return f"Step {view['number']} of {view['total']}: {view['step']['title']}"


def _minutes(seconds: float) -> str:
    minutes = seconds / 60
    return f"{minutes:g} minute{'' if minutes == 1 else 's'}" if minutes >= 1 else f"{seconds:g} seconds"


def _length(minutes: int) -> str:
    """``minutes`` in words: "40 minutes", "2 hours 35 minutes"."""
    hours, rest = divmod(minutes, 60)
    words = [f"{hours} hour{'' if hours == 1 else 's'}"] if hours else []
    return " ".join([*words, f"{rest} minutes"] if rest or not hours else words)


def _duration(study: Study) -> dict[str, str]:
    """How long the study takes, in words (study/protocol/duration.py)."""
    estimate = preset_duration(Preset.from_protocol(study.protocol))
    return {
        "typical": _length(rounded_minutes(estimate.typical_s)),
        "longest": _length(rounded_minutes(estimate.longest_s)),
    }


def _live(trials: TrialRunner, session: Session, found: Participant, view: dict[str, Any]) -> dict[str, Any]:
    """What web/templates/live_view.html needs to show the running trial of this step
    (``live`` false when none runs, here or on another instance that lives)."""
    running = progress.running_trial(session, found) if view["trial"] else None
    token = trials.session_token(running)
    if running is None or token is None:
        return {"live": False}
    input_url, viewer_url = trial_urls(token)
    step = view["step"]
    return {
        "live": True,
        "token": token,
        "scene": step["task"],
        "system": step["system"],
        "instruction": step["instruction"],
        "input_url": input_url,
        "viewer_url": viewer_url,
        "hud_heading": _heading(view),
        "mapping": found.mapping,
        "twist": SYSTEMS[running.system].uses_twist,
    }


def _cut_off(view: dict[str, Any]) -> bool:
    """Whether the step's latest run was cut off before its end (it runs again)."""
    latest = view["trial"]
    return latest is not None and latest["outcome"] == "interrupted"


def _step_context(
    trials: TrialRunner, session: Session, found: Participant, view: dict[str, Any], step: Step
) -> dict[str, Any]:
    shown = view["step"]
    kind = shown["kind"]
    if kind == "about_you":
        return {"questions": DEMOGRAPHICS, "age_min": AGES.start, "age_max": AGES.stop - 1}
    if kind == "joystick":
        return {"layout": "participant/base.html", "presets": JOYSTICK_PRESETS}
    if kind == "tutorial":
        assert step.system is not None  # a tutorial is about one system
        guide, headings, caption = _guide(step.system, list(step.modes))
        return {
            "mode_count": len(shown["modes"]),  # the modes to switch between: none in SCL
            "controls": control_keys(found.mapping),
            "mode_keys": MODE_KEYS,
            "guide": guide,
            "headings": headings,
            "picture_caption": caption,
            "cues_caption": CUES_CAPTION,
            "picture_url": f"/p/{found.token}/tutorial.png",
            "interrupted": _cut_off(view),
            **_live(trials, session, found, view),
        }
    if kind == "trial":
        return {
            "mode_count": len(shown["modes"]),
            "controls": control_keys(found.mapping),
            "practice": shown["trial_kind"] == "practice",
            "time_limit": _minutes(shown["time_limit_s"]),
            "interrupted": _cut_off(view),
            "redo": view["redo"],
            **_live(trials, session, found, view),
        }
    if kind == "tlx":
        intro = "for each question, choose the mark that fits how the task felt, from one end to the other."
        return {"items": TLX_SUBSCALES, "marks": list(TLX_MARKS), "intro": intro}
    if kind == "likert":
        intro = "for each question, choose from 1 (the least) to 7 (the most)."
        return {"items": LIKERT_ITEMS, "marks": list(LIKERT_POINTS), "intro": intro}
    if kind == "ranking":
        return {"places": PLACES[: len(view["labels"])], "ordinals": ORDINALS}
    if kind == "preference":
        return {"ordinals": ORDINALS}
    return {}


def _not_valid(request: Request) -> HTMLResponse:
    """A link no participant has: said in the participant's own layout, which names no
    system and leads nowhere else (the sandbox's pages would)."""
    context = {"heading": NOT_VALID_HEADING, "message": NOT_VALID_MESSAGE, "advice": None}
    return templates.TemplateResponse(
        request, "participant/error.html", context, status_code=status.HTTP_404_NOT_FOUND
    )


@router.get("/p/{token}", response_class=HTMLResponse)
def participant_page(request: Request, token: str, session: DatabaseDep, trials: TrialsDep) -> HTMLResponse:
    """The participant's current step (the same step at every reopening of the link)."""
    try:
        found = progress.participant_by_link(session, token)
    except progress.UnknownParticipantError:
        return _not_valid(request)
    view = progress.view(session, found, describe_task)
    shown = view["step"]
    context: dict[str, Any] = {
        "heading": _heading(view),
        "number": view["number"],
        "total": view["total"],
        "key": shown["key"],
        "kind": shown["kind"],
        "api": f"/api/p/{token}",
        "label": shown["system"],
        "task": shown["task"],
        "instruction": shown["instruction"],
        "labels": view["labels"],
        "code": view["code"],
        "left": study_of(session, found).closed_at is not None,  # a closed study's link
    }
    if context["left"]:
        context.update(heading=LEFT_HEADING, number=None, kind="finish")
        return templates.TemplateResponse(request, "participant/finish.html", context)
    study = study_of(session, found)
    if progress.awaiting_contact(found, study):  # no consent without whom to write to
        shown_error = {"heading": NOT_OPEN_HEADING, "message": NOT_OPEN_MESSAGE, "advice": None}
        return templates.TemplateResponse(request, "participant/error.html", shown_error)
    if shown["kind"] in ("welcome", "consent"):  # they say what is to come, and what is recorded
        context["kinds"] = {step.kind for step in progress.participant_plan(session, found)}
        context["contact"] = study.contact
    if shown["kind"] == "welcome":
        context["duration"] = _duration(study)
    step = progress.current_step(session, found)
    context["modes"] = list(step.modes)  # rendered as a count and the guides' words, never as names
    context.update(_step_context(trials, session, found, view, step))
    template = TEMPLATES.get(shown["kind"], shown["kind"])
    return templates.TemplateResponse(request, f"participant/{template}.html", context)


@router.get("/p/{token}/tutorial.png", response_class=FileResponse)
def tutorial_picture(request: Request, token: str, session: DatabaseDep) -> Response:
    """The frames picture of the system the current tutorial step is about."""
    try:
        found = progress.participant_by_link(session, token)
    except progress.UnknownParticipantError:
        return _not_valid(request)
    step = progress.current_step(session, found)
    picture = TUTORIAL_PICTURES / f"{step.system}.png"
    if step.kind != "tutorial" or not picture.is_file():
        return PlainTextResponse("There is no picture at this step.", status.HTTP_404_NOT_FOUND)
    return FileResponse(picture, media_type="image/png", headers={"cache-control": "no-store"})
