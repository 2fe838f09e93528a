"""With the sandbox off (POINTANDGO_SANDBOX=false) its pages say so, in HTML: `/` is
not there (404: a neutral page, without the sandbox's header, name or links) and
starting a session from the form is refused (403)."""

import urllib.error
import urllib.parse
import urllib.request

import pytest

from server.background import running_server
from tests.server.test_error_pages import SANDBOX_CHROME


@pytest.fixture(scope="module")
def server_without_sandbox():
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("POINTANDGO_SANDBOX", "false")
        with running_server() as url:
            yield url


def _refusal(request):
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(request, timeout=30)
    return refused.value.code, refused.value.headers["content-type"], refused.value.read().decode()


def test_the_start_page_says_the_sandbox_is_off(server_without_sandbox):
    code, kind, page = _refusal(server_without_sandbox + "/")
    assert code == 404
    assert kind.startswith("text/html")
    assert "sandbox is off" in page
    assert "<form" not in page, "not the sandbox's form"
    assert not SANDBOX_CHROME.search(page), "a neutral page: no sandbox header, name or link"


def test_the_sandbox_form_starts_no_session(server_without_sandbox):
    form = urllib.parse.urlencode({"scene": "banana", "system": "png", "seed": "0"}).encode()
    code, kind, page = _refusal(urllib.request.Request(server_without_sandbox + "/sandbox", form))
    assert code == 403
    assert kind.startswith("text/html")
    assert "sandbox is off" in page
