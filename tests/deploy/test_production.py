"""Production without a secret key is refused: by Compose before anything starts, and by
the app's image itself, in one line."""

from tests.deploy.stack import IMAGES, Stack, run


def test_compose_refuses_to_start_without_a_secret_key(stack: Stack, tmp_path):
    keyless = tmp_path / "keyless.env"
    kept = [
        line
        for line in stack.env_file.read_text().splitlines()
        if not line.startswith("POINTANDGO_SECRET_KEY=")
    ]
    keyless.write_text("\n".join(kept) + "\n")
    refused = Stack(stack.project, keyless, stack.ca_file, stack.https_port, stack.http_port).compose(
        "config", check=False
    )
    assert refused.returncode != 0
    assert "set POINTANDGO_SECRET_KEY in .env" in refused.stderr


def test_the_image_in_production_exits_without_a_secret_key():
    refused = run(
        ["docker", "run", "--rm", "-e", "POINTANDGO_ENVIRONMENT=production", IMAGES["APP_IMAGE"]],
        timeout_s=120,
        check=False,
    )
    assert refused.returncode == 2
    (said,) = refused.stderr.strip().splitlines()
    assert said.startswith("error: production needs a secret key: set POINTANDGO_SECRET_KEY"), said
