#!/usr/bin/env python3
"""Set-up and chores, with nothing but Python: the README's two commands.

    python3 dev.py run         install into .venv, then start the web server (http://127.0.0.1:8000)
    python3 dev.py test        the system packages the tests need (installed meanwhile), .venv with
                               the dev tools, lint and type-check; then the tests
    python3 dev.py benchmark   print the benchmarks' figures
    python3 dev.py pictures    refresh the README's pictures in docs/images/: the scenes, the
                               control frames, and screenshots of the pages (the browser tests);
                               and the tutorials' pictures in web/static/tutorial/
    python3 dev.py test-deploy the deployment (Dockerfile, docker-compose.yml) on real containers,
                               its images built here without a registry (as root: installs Docker);
                               DEPLOY_KEEP_IMAGES=1 keeps the images and wheels for the next run

Standard library only, so it runs on a machine that has just Python >= 3.11.
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
import venv
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
UV = BIN / ("uv.exe" if os.name == "nt" else "uv")
UV_RELEASES = "uv>=0.13,<0.14"
"""The installer of the project's packages (PyPI's, the versions pip would choose): a fresh
venv's [dev,train] in 7 s, where pip took 44 (no cache, one run of each). It reads no
pip.conf: an index other than PyPI is given in UV_INDEX_URL or uv.toml (uv's docs)."""
PICTURE_OPTIONS = ("--width", "960", "--height", "600")
PARALLEL = "not view3d"
"""The tests that dev.py test runs on its three workers (the others, one at a time, after)."""
SYSTEM_PACKAGES = ("libegl1", "libgl1-mesa-dri", "chromium", "r-base-core", "pspp")
"""Debian packages the tests need: EGL and Mesa's software rasteriser for MuJoCo's
offscreen rendering (tests/test_cli.py), Chromium for the browser tests, R and PSPP
(SPSS's free twin) to read the export bundle as a lab would (tests/study/test_export_readers.py)."""


def sh(*command: str | Path) -> None:
    """Run a command from the repository root; stop with its exit code if it fails."""
    completed = subprocess.run([str(part) for part in command], cwd=ROOT, env=_env(), check=False)
    if completed.returncode != 0:
        sys.exit(completed.returncode)


def sh_beside(beside: tuple[str | Path, ...], *command: str | Path) -> None:
    """Run ``command`` as :func:`sh` does, and ``beside`` at the same time, its output
    printed after; stop with the exit code of either that fails."""
    with tempfile.TemporaryFile("w+") as output:
        background = [str(part) for part in beside]
        started = subprocess.Popen(
            background, cwd=ROOT, env=_env(), stdout=output, stderr=subprocess.STDOUT, text=True
        )
        try:
            completed = subprocess.run([str(part) for part in command], cwd=ROOT, env=_env(), check=False)
        except BaseException:  # interrupted: the run beside goes too
            started.kill()
            raise
        started.wait()
        output.seek(0)
        named = shlex.join(Path(part).name if Path(part).is_absolute() else part for part in background)
        print(f"\n{named}, run beside:\n{output.read()}", flush=True)
    if completed.returncode or started.returncode:
        sys.exit(completed.returncode or started.returncode)


def _env() -> dict[str, str]:
    # Offscreen rendering without a display: EGL (Debian: libegl1, libgl1-mesa-dri).
    return {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def missing_system_packages(packages: tuple[str, ...] = SYSTEM_PACKAGES) -> list[str]:
    """The packages that dpkg does not list as installed (all of them, if there is
    no dpkg: then the machine is not Debian and the check below says what to do)."""
    if shutil.which("dpkg-query") is None:
        return list(packages)
    missing = []
    for package in packages:
        status = subprocess.run(
            ["dpkg-query", "-W", "-f=${Status}", package], capture_output=True, text=True, check=False
        )
        if "install ok installed" not in status.stdout:
            missing.append(package)
    return missing


TESTS_NEED = "EGL, Mesa's software OpenGL, Chromium at /usr/bin/chromium, R and PSPP"


def install_system_packages(packages: tuple[str, ...] = SYSTEM_PACKAGES, what: str = TESTS_NEED) -> None:
    """Install the missing packages with apt-get as root; where that cannot be
    done (not root, no apt-get), stop at once with the command that would."""
    command = system_packages_command(packages, what)
    if command:
        apt_install(command)


def system_packages_command(packages: tuple[str, ...] = SYSTEM_PACKAGES, what: str = TESTS_NEED) -> list[str]:
    """The apt-get command that installs the missing ``packages`` (none: []); where it
    cannot be run (not root, no apt-get), stop at once saying what would do."""
    missing = missing_system_packages(packages)
    if not missing:
        return []
    if shutil.which("apt-get") is None:
        sys.exit(
            f"the tests need {', '.join(missing)} (Debian's names): {what}; install them, then run this again"
        )
    command = ["apt-get", "install", "-y", "--no-install-recommends", *missing]
    if getattr(os, "geteuid", lambda: -1)() != 0:
        sys.exit(f"the tests need Debian packages that are missing: run\n  sudo {shlex.join(command)}")
    return command


def apt_install(command: list[str], *, captured: bool = False) -> None:
    """Run apt-get's ``command`` after an update of its lists; stop if either fails. With
    ``captured``, their output is printed only then (else it goes among what runs beside)."""
    apt_env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    packages = ", ".join(part for part in command[2:] if not part.startswith("-"))
    with tempfile.TemporaryFile("w+") as output:
        into, errors = (output, subprocess.STDOUT) if captured else (None, None)
        for step in (["apt-get", "update", "-qq"], command):
            done = subprocess.run(step, env=apt_env, check=False, stdout=into, stderr=errors)
            if done.returncode != 0:
                output.seek(0)
                sys.exit(f"{output.read()}could not install {packages}: `{' '.join(step)}` failed")
    if captured:
        print(f"installed {packages} (apt-get)", flush=True)


def install(extras: str = "", *, compile_all: bool = True) -> None:
    """Create .venv if needed and install the project (editable) into it with uv, which
    pip puts there first; without ``compile_all``, each module's bytecode is left to
    its first import."""
    if not (BIN / "python").exists():
        venv.EnvBuilder(with_pip=True).create(VENV)
    if not UV.exists():
        sh(BIN / "python", "-m", "pip", "install", "--quiet", UV_RELEASES)
    compiled = ("--compile-bytecode",) if compile_all else ()
    sh(UV, "pip", "install", "--quiet", "--python", BIN / "python", *compiled, "-e", f".{extras}")


def scene_names() -> list[str]:
    listing = subprocess.run(
        [str(BIN / "pointandgo"), "scenes"], cwd=ROOT, env=_env(), check=True, capture_output=True, text=True
    )
    return listing.stdout.split()


def run() -> None:
    """The app's main job: the web server, on the embedded defaults."""
    install()
    sh(BIN / "pointandgo", "serve")


def test() -> None:
    # The system packages install while the venv is made and the code linted (apt-get
    # keeps a core busy at most, and waits on its downloads); the tests need them, the
    # rest not. uv compiles nothing here: compileall does it.
    apt_command = system_packages_command()  # stops at once if they cannot be installed
    with ThreadPoolExecutor(max_workers=1) as apt:
        packages = apt.submit(apt_install, apt_command, captured=True) if apt_command else None
        install("[dev,train]", compile_all=False)
        # Python's bytecode caches, and pytest's of the test modules it rewrites, even where
        # the environment asks for none: else each of the run's processes (the workers, every
        # server and bot a test starts) compiles the sources again, and each worker's
        # collection took 15 s instead of 8 (git and the Docker build context leave
        # __pycache__ out).
        os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
        sh(BIN / "ruff", "check", ".")
        sh(BIN / "ruff", "format", "--check", ".")
        # The installed packages' own test suites (2 901 of 12 844 files) are never imported:
        # compiling them took 11 of the 41 CPU seconds. (compileall matches the whole path,
        # the checkout's own folders too: the pattern starts in site-packages.)
        skipped = r"site-packages/(.+/)?tests?/"
        sh(BIN / "python", "-m", "compileall", "-q", "-j", "0", "-x", skipped, VENV / "lib")
        if packages is not None:
            packages.result()
    # Both cores: each test module runs on one worker, so what a module shares (a demo
    # study, a server, a browser) is made once, the long modules first (tests/conftest.py);
    # the browser tests that draw the 3D view after, alone and one at a time (two
    # software-rendered 3D views at once, and one misses its time-outs). With the modules
    # that only compute beside them, on the core they seem to leave, they took 229-372 s
    # instead of 174 s alone, and those modules 198-324 s instead of 92 s.
    # mypy checks the types beside the workers, at the lowest priority, on the CPU they
    # leave idle (about 4 %), not before them (23 s on one core, the set-up's longest
    # step). Its errors are printed after the workers' and fail the command.
    checking = ("nice", "-n", "19", BIN / "mypy")
    workers = ("-n", "3", "--dist", "loadfile", "--no-loadscope-reorder")
    sh_beside(checking, BIN / "pytest", *workers, "-m", PARALLEL)
    sh(BIN / "pytest", "-m", "view3d", "tests/browser")


def benchmark() -> None:
    install("[dev]")  # psutil, for the memory figures
    for script in ("scene_step", "control_step", "tracking", "live_sessions", "session_memory"):
        sh(BIN / "python", f"benchmarks/{script}.py")


def pictures() -> None:
    install_system_packages()
    install("[dev]")
    for name in scene_names():
        out = f"docs/images/scene-{name}.png"
        sh(BIN / "pointandgo", "render", "--scene", name, "--out", out, *PICTURE_OPTIONS)
    near = ("--camera", "gripper_view", "--seed", "3", "--cues")
    for system in ("png", "cartesian"):
        out = f"docs/images/frames-{system}.png"
        view = ("--scene", "banana", *near, "--frames", system)
        sh(BIN / "pointandgo", "render", *view, "--out", out, "--width", "800", "--height", "500")
    # The tutorials' pictures (web/static/tutorial/), one per system, in the practice scene.
    for system in ("png", "png-vel", "cartesian", "scl"):
        out = f"web/static/tutorial/{system}.png"
        view = ("--scene", "practice", *near, "--frames", system)
        sh(BIN / "pointandgo", "render", *view, "--out", out, *PICTURE_OPTIONS, "--colors", "256")
    # The pages (sandbox.png, live.png): the browser tests that take them, writing here.
    sh(BIN / "pytest", "tests/browser", "-q", "-m", "pictures", "--pictures", "docs/images")


DEPLOY_PACKAGES = ("docker.io", "docker-compose", "debootstrap", "openssl")
"""Debian packages of test-deploy: Docker's engine and Compose 1.29 (the Compose v2 plugin
is used instead where the docker client has it), debootstrap for the images' base, and
openssl for the test's CA."""
DEPLOY_IMAGES = {
    "base": "pointandgo-test-base",
    "app": "pointandgo-test-app",
    "db": "pointandgo-test-db",
    "proxy": "pointandgo-test-proxy",
}
"""The images test-deploy builds; tests/deploy reads the last three from DEPLOY_*_IMAGE."""
DEPLOY_LABEL = "pointandgo.test-deploy=1"
"""Put on what test-deploy builds, so that its leftovers (a build's first stage) go with it."""
DEPLOY_PROJECTS = "pointandgo-deploy-test-"
"""How the Compose projects of tests/deploy begin (tests/deploy/stack.py)."""
BASE_SUITE = "bookworm"
"""The base's Debian: Python 3.11 (the project's), PostgreSQL 15 and Caddy 2.6."""
BASE_PACKAGES = ("python3", "python3-venv", "ca-certificates", "libgomp1", "postgresql-15", "caddy")
"""What the three images need of Debian: the app's Python (libgomp1 for Pinocchio's wheel),
the database's server and the proxy."""
BASE_LEFTOVERS = (
    "var/cache/apt/archives",
    "var/lib/apt/lists",
    "usr/share/doc",
    "usr/share/man",
    "usr/share/locale",
    "var/lib/postgresql/15/main",
    "etc/postgresql/15/main",
)
"""What of debootstrap's tree no image needs: the downloaded packages and lists, the
documentation, and the database cluster Debian's package made (the db image makes its own)."""


def test_deploy() -> None:
    """Build the deployment's images with no registry (a Debian base made by debootstrap,
    the app's wheels made here), run tests/deploy on them, then remove what it made."""
    install_system_packages(DEPLOY_PACKAGES, "Docker's engine, Compose, debootstrap and openssl")
    install("[dev]")
    engine = _docker_engine()
    started = time.monotonic()
    try:
        _build_deploy_images()
        tests = subprocess.run(
            [str(BIN / "pytest"), "tests/deploy", "-p", "no:cacheprovider", "-rA"],
            cwd=ROOT,
            env={
                **_env(),
                "DEPLOY_TESTS": "1",
                **{f"DEPLOY_{k.upper()}_IMAGE": v for k, v in DEPLOY_IMAGES.items()},
            },
            check=False,
        )
    finally:
        _remove_deploy_leftovers(keep_images=os.environ.get("DEPLOY_KEEP_IMAGES") == "1")
        if engine is not None:
            engine.terminate()
            engine.wait(timeout=60)
        print(f"test-deploy: {time.monotonic() - started:.0f} s in all", flush=True)
    sys.exit(tests.returncode)


@contextmanager
def _timed(step: str) -> Iterator[None]:
    began = time.monotonic()
    yield
    print(f"test-deploy: {step}: {time.monotonic() - began:.0f} s", flush=True)


def _docker_engine() -> subprocess.Popen[bytes] | None:
    """Start dockerd when no engine answers (its log in the temporary folder); the process
    started, or None when one ran already."""
    if _docker_answers():
        return None
    if getattr(os, "geteuid", lambda: -1)() != 0:
        sys.exit("no Docker engine answers: start one (sudo dockerd), then run this again")
    log = Path(tempfile.gettempdir()) / "pointandgo-dockerd.log"
    with log.open("ab") as output:
        engine = subprocess.Popen(
            ["dockerd"], stdout=output, stderr=subprocess.STDOUT, start_new_session=True
        )
    deadline = time.monotonic() + 60
    while not _docker_answers():
        if engine.poll() is not None or time.monotonic() > deadline:
            sys.exit(f"dockerd did not start: {log}")
        time.sleep(0.5)
    return engine


def _docker_answers() -> bool:
    return subprocess.run(["docker", "info"], capture_output=True, check=False).returncode == 0


def _build_deploy_images() -> None:
    base = DEPLOY_IMAGES["base"]
    with_base = ("--label", DEPLOY_LABEL, "--build-arg", f"BASE={base}")
    if not _docker_output("image", "ls", "-q", base):
        with _timed("the base image (debootstrap and import)"):
            _build_base_image(base)
    with _timed("the app's wheels"):
        wheels = ROOT / "deploy" / "wheels"
        # The venv's pip is Python's bundled one (uv installs the packages): a current pip
        # builds the wheels, as the image's own pip installs them.
        sh(BIN / "python", "-m", "pip", "install", "--quiet", "--upgrade", "pip")
        sh(BIN / "python", "-m", "pip", "wheel", "--quiet", "-w", wheels, ".", "setuptools>=69,<81")
        for own in wheels.glob("pointandgo-*.whl"):  # the image installs the sources under test
            own.unlink()
    with _timed("the app's image"):
        sh(
            "docker",
            "build",
            "-q",
            "-t",
            DEPLOY_IMAGES["app"],
            *with_base,
            "--build-arg",
            "PIP_NO_INDEX=1",
            ".",
        )
    with _timed("the database's and the proxy's images"):
        sh("docker", "build", "-q", "-t", DEPLOY_IMAGES["db"], *with_base, "deploy/test-images/postgres")
        sh("docker", "build", "-q", "-t", DEPLOY_IMAGES["proxy"], *with_base, "deploy/test-images/caddy")


def _build_base_image(name: str) -> None:
    """Debian's own packages, by debootstrap from this machine's mirror, as an image."""
    rootfs = Path(tempfile.mkdtemp(prefix="pointandgo-rootfs-"))
    try:
        include = f"--include={','.join(BASE_PACKAGES)}"
        log = Path(tempfile.gettempdir()) / "pointandgo-debootstrap.log"
        with log.open("w") as output:  # a line per package: kept for a failure, not printed
            made = subprocess.run(
                ["debootstrap", "--variant=minbase", include, BASE_SUITE, str(rootfs), _debian_mirror()],
                stdout=output,
                stderr=subprocess.STDOUT,
                check=False,
            )
        if made.returncode != 0:
            sys.exit(f"debootstrap failed: {log}")
        for leftover in BASE_LEFTOVERS:
            shutil.rmtree(rootfs / leftover, ignore_errors=True)
        tar = subprocess.Popen(["tar", "-C", str(rootfs), "-c", "."], stdout=subprocess.PIPE)
        imported = subprocess.run(
            ["docker", "import", "--change", f"LABEL {DEPLOY_LABEL}", "-", name],
            stdin=tar.stdout,
            check=False,
        )
        if tar.wait() != 0 or imported.returncode != 0:
            sys.exit(f"could not make the image {name} from {rootfs}")
    finally:
        shutil.rmtree(rootfs, ignore_errors=True)


def _debian_mirror() -> str:
    """The Debian mirror of this machine's apt sources (one-line or deb822), read here so
    that no mirror is written into the repository."""
    for sources in sorted(Path("/etc/apt/sources.list.d").glob("*.sources")):
        for stanza in sources.read_text().split("\n\n"):
            fields = dict(
                (key.strip(), value.split())
                for key, _, value in (line.partition(":") for line in stanza.splitlines())
                if value and not key.startswith("#")
            )
            if "deb" in fields.get("Types", []) and BASE_SUITE in fields.get("Suites", []):
                return fields["URIs"][0]
    for listing in [Path("/etc/apt/sources.list"), *sorted(Path("/etc/apt/sources.list.d").glob("*.list"))]:
        lines = listing.read_text().splitlines() if listing.exists() else []
        for words in (line.split() for line in lines):
            words = [word for word in words if not word.startswith("[") and not word.endswith("]")]
            if len(words) >= 3 and words[0] == "deb" and words[2] == BASE_SUITE:
                return words[1]
    sys.exit(
        f"no Debian {BASE_SUITE} mirror in /etc/apt/sources.list*: test-deploy reads the base's from there"
    )


def _docker_output(*arguments: str) -> list[str]:
    listed = subprocess.run(["docker", *arguments], capture_output=True, text=True, check=False)
    return listed.stdout.split()


def _remove_deploy_leftovers(*, keep_images: bool) -> None:
    """The containers, volumes and networks of tests/deploy's Compose projects (a test run
    killed part way leaves them), and unless kept, the images and wheels test-deploy made."""
    for kind, force in (("container", ["-f"]), ("volume", ["-f"]), ("network", [])):
        listing = ("ps", "-aq") if kind == "container" else (kind, "ls", "-q")
        found = _docker_output(*listing, "--filter", f"name={DEPLOY_PROJECTS}")
        if found:
            subprocess.run(["docker", kind, "rm", *force, *found], capture_output=True, check=False)
    if keep_images:
        return
    made = [image for image in DEPLOY_IMAGES.values() if _docker_output("image", "ls", "-q", image)]
    subprocess.run(["docker", "image", "rm", "-f", *made], capture_output=True, check=False)
    subprocess.run(
        ["docker", "image", "prune", "-f", "--filter", f"label={DEPLOY_LABEL}"],
        capture_output=True,
        check=False,
    )
    for wheel in (ROOT / "deploy" / "wheels").glob("*.whl"):
        wheel.unlink()


COMMANDS = {
    "run": run,
    "test": test,
    "benchmark": benchmark,
    "pictures": pictures,
    "test-deploy": test_deploy,
}

if __name__ == "__main__":
    if len(sys.argv) != 2 or sys.argv[1] not in COMMANDS:
        sys.exit(f"usage: python3 dev.py {{{','.join(COMMANDS)}}}")
    COMMANDS[sys.argv[1]]()
