"""Server-rendered pages: the sandbox (choose a task and a system) and a live session's page.

The sandbox can be switched off (Settings.sandbox): then `/` and `POST /sandbox`
answer a page that says so (404 and 403), and only a study starts sessions."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Form, Request, status
from fastapi.responses import HTMLResponse, RedirectResponse
from fastapi.templating import Jinja2Templates

from controllers import SYSTEM_NAMES, SYSTEMS, system_modes
from scenes import SCENE_NAMES, TASKS
from server.live.session import LiveSession
from server.webapp.deps import SandboxSessionDep, open_session, sandbox_on
from web import TEMPLATES_DIR

router = APIRouter(tags=["pages"])
templates = Jinja2Templates(directory=TEMPLATES_DIR)

SYSTEM_SUMMARIES = {
    "cartesian": "Cartesian mode switching: move along the base axes, turn about the gripper's own axes.",
    "png": "Point and Go: go where the gripper points, sweep with the wrist; position-controlled rotation.",
    "png-vel": "Point and Go with velocity-controlled rotation (the paper's ablation).",
    "scl": "SCL, the learned baseline: the stick's two tilts drive the whole arm through a map trained "
    "for the task; no modes. Banana, cereal, cabinet and practice only.",
}


@router.get("/", response_class=HTMLResponse, dependencies=[Depends(sandbox_on)])
def sandbox(request: Request) -> HTMLResponse:
    scenes = [{"name": name, "instruction": TASKS[name].instruction} for name in SCENE_NAMES]
    systems = [{"name": name, "summary": SYSTEM_SUMMARIES[name]} for name in SYSTEM_NAMES]
    return templates.TemplateResponse(request, "sandbox.html", {"scenes": scenes, "systems": systems})


JOYSTICK_PRESETS = (
    ("flight-stick", "3-axis flight stick (x, y, twist)"),
    ("standard", "Standard gamepad (left stick; right stick x or the bumpers twist)"),
)


@router.get("/joystick", response_class=HTMLResponse)
def joystick_check(request: Request) -> HTMLResponse:
    """Live axes and buttons, and the mapping editor (saved per browser)."""
    return templates.TemplateResponse(request, "joystick.html", {"presets": JOYSTICK_PRESETS})


@router.post("/sandbox", dependencies=[Depends(sandbox_on)])
def start_sandbox(
    request: Request,
    scene: Annotated[str, Form()],
    system: Annotated[str, Form()],
    seed: Annotated[int, Form(ge=0, le=2**31 - 1)] = 0,
) -> RedirectResponse:
    session = open_session(request, scene, system, seed)
    return RedirectResponse(f"/live/{session.token}", status_code=status.HTTP_303_SEE_OTHER)


@router.get("/live/{token}", response_class=HTMLResponse)
def live_page(request: Request, session: SandboxSessionDep) -> HTMLResponse:
    return templates.TemplateResponse(request, "live.html", live_view_context(session))


def live_view_context(session: LiveSession) -> dict[str, object]:
    """What web/templates/live_view.html needs to show a session's view and HUD; the
    system's modes (with one, as SCL has, the page shows no mode key) and whether it
    uses the twist (SCL does not: no twist keys)."""
    token = session.token
    return {
        "token": token,
        "scene": session.scene_name,
        "system": session.system_name,
        # The current trial's, with its target (the HUD keeps it up to date after a reset).
        "instruction": str(session.state()["instruction"]),
        "input_url": f"/ws/sessions/{token}/input",
        "viewer_url": f"/viewer/{token}/",  # its socket: viser's default (routes/viewer.py)
        "modes": system_modes(session.system_name),
        "twist": SYSTEMS[session.system_name].uses_twist,
    }
