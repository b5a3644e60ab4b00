"""Files no registry has come from their pinned upstream URL; offline, a mirror serves them.

No test here touches the network: downloads go to a local HTTP server or to a local port
nothing listens on.
"""

from __future__ import annotations

import functools
import http.server
import shutil
import threading
from dataclasses import replace
from pathlib import Path

import pytest

from skillmotion_io.assets import PACKAGES, fetch, is_fetched, package_dir
from skillmotion_io.checksums import file_sha256
from skillmotion_io.cli.main import main
from skillmotion_io.core.errors import AssetError

UNREACHABLE = "http://127.0.0.1:9/twist2_1017_20k.onnx"  # the discard port: connection refused


@pytest.fixture
def cache(tmp_path, monkeypatch) -> Path:
    monkeypatch.setenv("SKILLMOTION_ASSETS", str(tmp_path / "cache"))
    monkeypatch.delenv("SKILLMOTION_ASSET_MIRROR", raising=False)
    return tmp_path / "cache"


def _with_urls(monkeypatch, *urls: str) -> None:
    monkeypatch.setitem(PACKAGES, "twist2", replace(PACKAGES["twist2"], urls=urls))


class _Server:
    """A local HTTP server over one directory, counting the requests it answers."""

    def __init__(self, root: Path) -> None:
        self.requests: list[str] = []
        outer = self

        class Handler(http.server.SimpleHTTPRequestHandler):
            def log_message(self, *args: object) -> None:
                outer.requests.append(self.path)

        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0),
                                                     functools.partial(Handler, directory=str(root)))
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


@pytest.fixture
def server(tmp_path):
    root = tmp_path / "www"
    root.mkdir()
    srv = _Server(root)
    yield srv, root
    srv.close()


def test_twist2_is_pinned_to_its_public_upstream_file(twist2_policy):
    pkg = PACKAGES["twist2"]
    assert pkg.urls[0] == ("https://raw.githubusercontent.com/amazon-far/TWIST2/"
                           "d5c7108e9ef82d1b8770e5b692f27a1294f3aa8a/assets/ckpts/twist2_1017_20k.onnx")
    assert all(u.startswith("https://raw.githubusercontent.com/amazon-far/TWIST2/") and u.endswith(pkg.filename)
               for u in pkg.urls)
    assert file_sha256(twist2_policy) == pkg.sha256  # the pin is the mirror file's checksum


def test_a_failed_download_says_where_it_tried_and_how_to_use_a_mirror(cache, monkeypatch):
    _with_urls(monkeypatch, UNREACHABLE)
    with pytest.raises(AssetError) as err:
        fetch("twist2")
    message = str(err.value)
    assert err.value.code == "SKM901"
    assert UNREACHABLE in message and "--mirror DIR" in message and "SKILLMOTION_ASSET_MIRROR" in message
    assert PACKAGES["twist2"].sha256 in message  # which file to put there
    assert "\n" not in message
    assert not is_fetched("twist2") and not package_dir("twist2").exists()


def test_the_cli_reports_a_failed_download_in_one_line(cache, monkeypatch, capsys):
    _with_urls(monkeypatch, UNREACHABLE)
    assert main(["assets", "fetch", "twist2"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "SKM901" in err[0] and UNREACHABLE in err[0] and "--mirror DIR" in err[0]


def test_without_a_mirror_the_file_is_downloaded_and_verified(cache, monkeypatch, server, twist2_policy):
    srv, root = server
    shutil.copy(twist2_policy, root / twist2_policy.name)
    _with_urls(monkeypatch, f"{srv.url}/{twist2_policy.name}")
    result = fetch("twist2")
    assert result.source == f"{srv.url}/{twist2_policy.name}" and is_fetched("twist2")
    assert file_sha256(result.path / twist2_policy.name) == PACKAGES["twist2"].sha256
    assert fetch("twist2").source == "cache" and len(srv.requests) == 1


def test_a_download_of_other_bytes_is_refused_and_the_next_url_tried(cache, monkeypatch, server, twist2_policy):
    srv, root = server
    (root / "tampered.onnx").write_bytes(b"not the policy")
    _with_urls(monkeypatch, f"{srv.url}/tampered.onnx")
    with pytest.raises(AssetError, match="SHA-256 mismatch") as err:
        fetch("twist2")
    assert "tampered.onnx" in str(err.value) and "--mirror DIR" in str(err.value)
    assert not is_fetched("twist2") and not package_dir("twist2").exists()

    shutil.copy(twist2_policy, root / twist2_policy.name)
    _with_urls(monkeypatch, f"{srv.url}/tampered.onnx", UNREACHABLE, f"{srv.url}/{twist2_policy.name}")
    assert fetch("twist2").source == f"{srv.url}/{twist2_policy.name}"


def test_a_mirror_is_used_before_the_network_and_still_verified(cache, monkeypatch, server, twist2_policy,
                                                                 tmp_path):
    srv, root = server
    shutil.copy(twist2_policy, root / twist2_policy.name)
    _with_urls(monkeypatch, f"{srv.url}/{twist2_policy.name}")
    bad = tmp_path / "bad-mirror"
    bad.mkdir()
    (bad / twist2_policy.name).write_bytes(b"tampered")
    with pytest.raises(AssetError, match="SHA-256 mismatch"):
        fetch("twist2", mirrors=[bad])  # a mirror's file is checked, and a wrong one is not replaced silently
    assert not srv.requests and not is_fetched("twist2")
    monkeypatch.setenv("SKILLMOTION_ASSET_MIRROR", str(twist2_policy.parent))
    result = fetch("twist2")
    assert result.source.startswith("mirror") and not srv.requests
