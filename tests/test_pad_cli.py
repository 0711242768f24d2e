"""``jaxcalli pad`` on the command line: registration, the missing extra, bad arguments, and one
real run in a subprocess (the URL it prints serves the page; Ctrl+C and SIGTERM stop it cleanly, exit 130 / 143)."""

import os
import signal
import socket
import subprocess
import sys
import time

import pytest

import jaxcalli.cli as cli
from jaxcalli.pad.cli import INSTALL_HINT

from .signals import sigint_default


def test_pad_is_a_subcommand_with_its_options(capsys):
    assert cli.main(["--help"]) == 0
    assert "pad" in capsys.readouterr().out
    assert cli.main(["pad", "--help"]) == 0
    out = capsys.readouterr().out
    for opt in ("--port", "--out", "--host", "--no-browser", "--box", "--writing-speed", "--no-resegment", "--max-accel"):
        assert opt in out


def test_without_the_extra_it_exits_2_with_the_install_command(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "starlette", None)  # import starlette -> ImportError
    assert cli.main(["pad", "--no-browser", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'jaxcalli[pad]'" in err and INSTALL_HINT in err


def test_bad_arguments_exit_2_with_one_line(capsys, tmp_path):
    pytest.importorskip("uvicorn")
    (tmp_path / "file").write_text("x")
    assert cli.main(["pad", "--no-browser", "--out", str(tmp_path / "file")]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert cli.main(["pad", "--port", "70000"]) == 2
    assert "port" in capsys.readouterr().err
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        port = busy.getsockname()[1]
        assert cli.main(["pad", "--no-browser", "--port", str(port), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"cannot listen on 127.0.0.1:{port}" in err and "--port 0" in err


@pytest.mark.parametrize(
    "signum, status, said", [(signal.SIGINT, 130, "jaxcalli: interrupted"), (signal.SIGTERM, 143, "jaxcalli: terminated")]
)
def test_a_real_run_prints_a_url_that_serves_the_page_and_stops_on_ctrl_c_or_sigterm(tmp_path, signum, status, said):
    httpx = pytest.importorskip("httpx")
    pytest.importorskip("uvicorn")
    code = "import sys; from jaxcalli.cli import main; sys.exit(main(sys.argv[1:]))"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    with sigint_default():
        proc = subprocess.Popen(
            [sys.executable, "-c", code, "pad", "--port", "0", "--no-browser", "--out", str(tmp_path)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
    try:
        line = proc.stdout.readline()
        assert line.startswith("jaxcalli pad: http://127.0.0.1:") and "/#token=" in line, line + proc.stderr.read()
        url = line.split(" ", 2)[2].strip()
        base, token = url.split("/#token=")
        assert len(token) >= 32
        for _ in range(100):  # the socket listens before the server loop starts
            try:
                page = httpx.get(base + "/", timeout=10)
                break
            except httpx.TransportError:
                time.sleep(0.1)
        assert page.status_code == 200 and "jaxcalli pad" in page.text
        assert httpx.post(base + "/api/plan", json={}, timeout=10).status_code == 403  # no token
        proc.send_signal(signum)  # Ctrl+C, or what service managers and `timeout` send
        assert proc.wait(timeout=30) == status  # a clean stop whose status says it was interrupted
        out, err = proc.stdout.read(), proc.stderr.read()
        assert "jaxcalli pad: stopped" in out and err.strip().splitlines() == [said], err
        assert "Traceback" not in err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
        proc.stderr.close()
