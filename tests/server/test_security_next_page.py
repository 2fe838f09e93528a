"""Where a login leads: whatever ``next`` holds, the browser stays on this server, under
/admin. Checked as a property over any text, resolved the way a browser resolves a
Location header against the login page's address: by the WHATWG URL standard (ada-url),
not by urllib, which differs where it matters (``///admin/x`` is a path of this server
to urllib, and the host ``admin`` to a browser)."""

from urllib.parse import urlsplit

import ada_url
from hypothesis import example, given
from hypothesis import strategies as st

from server.webapp.security.next_page import ADMIN_HOME, local_admin_page

LOGIN_PAGE = "https://lab.example.org/admin/login"


@given(st.text() | st.from_regex(r"\A[/\\]{0,3}(admin)?[/@:?#.\\a-z]{0,12}\Z"))
@example("//evil.example/admin/")
@example("/\\evil.example")
@example("/admin\t//evil.example")
@example("https:evil.example")
@example("/admin/../../evil")
@example("///admin/x")
@example("\\\\admin/x")
@example("/\\/admin/x")
def test_a_login_never_leads_off_the_admin_side(next_page):
    chosen = local_admin_page(next_page)

    landed = urlsplit(ada_url.join_url(LOGIN_PAGE, chosen))
    assert landed.netloc == "lab.example.org"
    assert landed.scheme == "https"
    assert landed.path == "/admin" or landed.path.startswith("/admin/")
    assert chosen in (ADMIN_HOME, next_page)


def test_admin_pages_are_kept_as_asked():
    for page in ("/admin/", "/admin", "/admin/studies/3?tab=participants", "/admin/audit#top"):
        assert local_admin_page(page) == page


def test_a_browser_and_urllib_differ_on_three_slashes():
    """Why the property resolves as a browser does (if this fails, the resolver is wrong)."""
    assert urlsplit(ada_url.join_url(LOGIN_PAGE, "///admin/x")).netloc == "admin"
