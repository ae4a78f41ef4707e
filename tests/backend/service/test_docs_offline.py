"""``/docs`` works offline: Swagger UI loads only same-origin assets, and the app serves them."""

from __future__ import annotations

from html.parser import HTMLParser
from pathlib import Path

from fastapi.testclient import TestClient

from backend.service import create_app
from backend.settings import REPO_ROOT, Settings
from tests.backend.fakes import make_rig

VENDOR = REPO_ROOT / "frontend" / "vendor"


class _Assets(HTMLParser):
    """Collects every ``src`` and ``href`` of the page."""

    def __init__(self) -> None:
        super().__init__()
        self.urls: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.urls += [v for k, v in attrs if k in ("src", "href") and v is not None]


def _asset_urls(html: str) -> list[str]:
    parser = _Assets()
    parser.feed(html)
    return parser.urls


def test_docs_reference_only_same_origin_assets_and_they_are_served(tmp_path: Path) -> None:
    assert (VENDOR / "swagger-ui-bundle.js").is_file(), "run frontend/build.sh (make does) first"
    settings = Settings(data_dir=tmp_path, frontend_dir=REPO_ROOT / "frontend")
    with TestClient(create_app(settings, make_rig(settings))) as client:
        page = client.get("/docs")
        assert page.status_code == 200 and "SwaggerUIBundle(" in page.text
        assert "://" not in page.text  # no CDN, no online validator, no absolute URL at all
        assert '"validatorUrl": null' in page.text
        urls = _asset_urls(page.text)
        assert len(urls) == 3  # script, stylesheet, favicon
        for url in urls:
            assert url.startswith("/") and not url.startswith("//"), url
            r = client.get(url)
            assert r.status_code == 200 and len(r.content) > 100, url
        types = {client.get(u).headers["content-type"].split(";")[0] for u in urls}
        assert types == {"text/javascript", "text/css", "image/png"}
        spec = client.get("/openapi.json")
        assert spec.status_code == 200 and "/api/state" in spec.json()["paths"]
        assert client.get("/redoc").status_code == 404  # ReDoc would need a CDN: disabled
