"""The pad's server over real HTTP (uvicorn on an ephemeral port): plan, ink, save, every refusal,
concurrent requests. One server for the module; plans are small (0.3 m box, path times) so
that JAX compiles one problem size for most tests."""

import json
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("starlette")
pytest.importorskip("uvicorn")
httpx = pytest.importorskip("httpx")

import jaxcalli.cli as cli  # noqa: E402
from jaxcalli.errors import PlanCheckError  # noqa: E402
from jaxcalli.options import PlanOptions  # noqa: E402
from jaxcalli.pad.protocol import MAX_BODY_BYTES  # noqa: E402
from jaxcalli.pad.server import TOKEN_HEADER, PadServer, allowed_hosts  # noqa: E402
from jaxcalli.pad.service import PadService  # noqa: E402
from jaxcalli.sources import load_json  # noqa: E402
from jaxcalli.trajectory import read_trajectory  # noqa: E402

FRAME = {"width": 1000, "height": 1000, "y_down": True}
SMALL = {"box": 0.3, "resegment": False}


def strokes():
    """Three strokes in pad units (y down) with times and, for two of them, pen pressure."""
    out, t0 = [], 0.0
    for i in range(3):
        n = 24
        x = np.linspace(200, 800, n)
        y = 250 + 250 * i + 40 * np.sin(np.linspace(0, 3, n))
        t = t0 + np.arange(n) / 60
        t0 = t[-1] + 0.4
        pen = i != 1
        out.append(
            {
                "points": np.stack([x, y], 1).round(2).tolist(),
                "t": t.tolist(),
                "pointer": "pen" if pen else "mouse",
                "pressure": np.linspace(0.2, 0.8, n).tolist() if pen else None,
            }
        )
    return out


def body(*names, options=SMALL):
    return {"characters": [{"name": n, "strokes": strokes(), "frame": FRAME} for n in names or ("c",)], "options": options}


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    out = tmp_path_factory.mktemp("pad") / "out"
    srv = PadServer(PadService(out, PlanOptions()), "127.0.0.1", 0).start()
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def client(server):
    with httpx.Client(base_url=server.base_url, headers={TOKEN_HEADER: server.token}, timeout=300) as c:
        yield c


def folder(server) -> Path:
    return Path(server.service.out)


def files(d: Path) -> list[str]:
    return sorted(p.name for p in d.iterdir()) if d.exists() else []


def polyline_distance(points, polyline):
    """Distance of each (K, 2) point to the nearest segment of an (M, 2) polyline."""
    a, b = polyline[:-1][None], polyline[1:][None]
    p = points[:, None]
    ab = b - a
    s = np.clip(np.sum((p - a) * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-12), 0, 1)
    return np.min(np.linalg.norm(p - (a + s[..., None] * ab), axis=-1), axis=1)


def test_the_page_and_its_files_are_served_with_a_strict_policy(server):
    r = httpx.get(server.base_url + "/")
    assert r.status_code == 200 and "<canvas" in r.text and 'src="pad.js"' in r.text
    assert "script-src 'self'" in r.headers["content-security-policy"]
    assert server.token not in r.text  # the token lives only in the URL fragment
    js = httpx.get(server.base_url + "/pad.js")
    assert js.status_code == 200 and "setPointerCapture" in js.text and "getCoalescedEvents" in js.text
    assert httpx.get(server.base_url + "/pad.css").headers["content-type"].startswith("text/css")
    config = httpx.get(server.base_url + "/api/config").json()
    assert config["options"]["resegment"] is True and config["ranges"]["box"]["max"] == 5.0


def test_plan_answers_the_path_over_the_writing_and_the_ink(client):
    r = client.post("/api/plan", json=body("c"))
    assert r.status_code == 200, r.text
    answer = r.json()
    (plan,) = answer["plans"]
    assert plan["name"] == "c" and answer["seconds"]["plan"] > 0 and answer["cached"] is False
    assert len(plan["pen"]) == 3  # one contact per stroke
    t, xy, z = (np.asarray(plan["path"][k]) for k in ("t", "xy", "z_mm"))
    assert np.all(np.diff(t) > 0) and t[-1] == pytest.approx(plan["summary"]["duration_s"], abs=1e-4)
    # brush-down samples lie on the strokes as written, in pad units (0.2 m across 1000 units)
    down = z <= 0
    tolerance = plan["summary"]["ink_error_m"] * 1000 / 0.2 + 1.0
    near = np.min([polyline_distance(xy[down], np.asarray(s["points"])) for s in strokes()], axis=0)
    assert down.sum() > 50 and near.max() <= tolerance
    # and the lifted samples go up to the transit height between strokes
    assert z.max() > 0.5 * plan["summary"]["min_transit_height_m"] * 1e3
    assert client.post("/api/plan", json=body("c")).json()["cached"] is True

    ink = client.post("/api/ink", json={"id": answer["id"]})
    assert ink.status_code == 200, ink.text
    (one,) = ink.json()["ink"]
    assert one["png"].startswith("data:image/png;base64,")
    left, top, width, height = one["rect"]
    assert left < 200 and left + width > 800 and top < 250 and top + height > 750  # the image covers the writing
    assert 0 < one["metrics"]["ink_iou"] <= 1


def test_save_writes_both_files_that_jaxcalli_plan_reads(server, client, tmp_path):
    r = client.post("/api/save", json=body("s1", "s2"))
    assert r.status_code == 200, r.text
    out = folder(server)
    assert {"s1.strokes.json", "s1.trajectory.json", "s2.strokes.json", "s2.trajectory.json"} <= set(files(out))
    ch = load_json(out / "s1.strokes.json")
    assert [s.points.shape[0] for s in ch.strokes] == [24, 24, 24]
    assert ch.strokes[1].pressure is None
    np.testing.assert_array_equal(ch.strokes[0].t, strokes()[0]["t"])
    traj = read_trajectory(out / "s1.trajectory.json")
    assert traj.name == "s1" and len(traj.pen) == 3
    assert (
        cli.main(
            ["plan", str(out / "s1.strokes.json"), "--out", str(tmp_path), "--no-plot", "-q", "--no-resegment", "--box", "0.3"]
        )
        == 0
    )
    (written,) = tmp_path.glob("*.trajectory.json")
    again = read_trajectory(written)
    np.testing.assert_allclose(again.control_points, traj.control_points, atol=1e-9)  # the same plan


def test_plan_with_the_default_options_resegments(client):
    r = client.post("/api/plan", json=body("d", options={"box": 0.3}))
    assert r.status_code == 200, r.text
    assert r.json()["plans"][0]["summary"]["times"] == "re-segmented"


def bad(client, expect, *words, **kw):
    r = client.post("/api/plan", **kw) if "method" not in kw else client.request(kw.pop("method"), "/api/plan", **kw)
    assert r.status_code == expect, r.text
    message = r.json()["error"]
    for w in words:
        assert w in message, message
    return message


def test_wrong_or_missing_token_is_refused(client):
    bad(client, 403, "token", json=body(), headers={TOKEN_HEADER: "guess"})
    with httpx.Client(base_url=str(client.base_url)) as anonymous:
        assert anonymous.post("/api/save", json=body()).status_code == 403


def test_wrong_host_is_refused_even_for_the_page(server, client):
    bad(client, 403, "Host", json=body(), headers={"Host": f"evil.example:{server.port}"})
    r = httpx.get(server.base_url + "/", headers={"Host": "attacker.test"})
    assert r.status_code == 403 and "Host" in r.json()["error"]
    assert httpx.get(server.base_url + "/", headers={"Host": f"localhost:{server.port}"}).status_code == 200


def test_allowed_hosts_are_the_loopback_names_and_the_host_given():
    assert allowed_hosts(8765) == {"127.0.0.1:8765", "localhost:8765", "[::1]:8765"}
    assert "192.168.1.20:8765" in allowed_hosts(8765, "192.168.1.20")
    assert "[fe80::1]:8765" in allowed_hosts(8765, "fe80::1")
    assert "localhost" in allowed_hosts(80)  # browsers leave the default port out


def test_other_origins_and_form_posts_are_refused(client):
    bad(client, 403, "refused", json=body(), headers={"Origin": "http://evil.example"})
    bad(client, 415, "application/json", content=json.dumps(body()), headers={"Content-Type": "text/plain"})


def test_oversized_requests_are_refused_by_length_and_while_streaming(client):
    bad(client, 413, "limit", content=b" " * (MAX_BODY_BYTES + 1), headers={"Content-Type": "application/json"})

    def chunks():  # no Content-Length: chunked transfer
        for _ in range(MAX_BODY_BYTES // 2**20 + 2):
            yield b" " * 2**20

    bad(client, 413, "limit", content=chunks(), headers={"Content-Type": "application/json"})


def test_malformed_and_invalid_requests_get_one_line_json_errors(client):
    bad(client, 400, "not valid JSON", content=b"{nope", headers={"Content-Type": "application/json"})
    b = body()
    b["characters"][0]["strokes"][0]["t"][3] = 0.0
    bad(client, 400, "stroke 0, point 3", "increase strictly", json=b)
    bad(client, 400, "options.box", json=body(options={"box": 50}))
    bad(client, 400, "margin", json=body(options={"box": 0.05}))  # the layout's own check
    assert client.post("/api/ink", json={"id": "0" * 32}).status_code == 404
    assert client.post("/api/ink", json={"plan": 1}).status_code == 400
    r = client.get("/api/plan")
    assert r.status_code == 405 and "error" in r.json()
    assert client.get("/nothing").json() == {"error": "Not Found"}


def test_names_that_would_leave_the_folder_write_nothing(server, client):
    before = files(folder(server))
    for name in ("../escape", "..", "a/b", "/abs", "x\\y"):
        r = client.post("/api/save", json=body(name))
        assert r.status_code == 400 and "name" in r.json()["error"]
    assert files(folder(server)) == before
    assert not (folder(server).parent / "escape.strokes.json").exists()


def test_a_plan_that_fails_saves_nothing(server, client, monkeypatch):
    def failing(chars, options, names):
        raise PlanCheckError(f"{names[0]}: the plan fails its checks (stand-in)")

    monkeypatch.setattr(server.service, "_planner", failing)
    before = files(folder(server))
    r = client.post("/api/save", json=body("fails", options={**SMALL, "writing_speed": 0.05}))
    assert r.status_code == 422 and "fails its checks" in r.json()["error"]
    assert files(folder(server)) == before  # no file, no temporary folder


def test_a_write_that_fails_leaves_the_folder_as_it_was(server, client, monkeypatch):
    import jaxcalli.pad.service as service

    assert client.post("/api/save", json=body("w1", "w2")).status_code == 200
    out = folder(server)
    before = {f: (out / f).read_bytes() for f in files(out)}
    calls, real = [], service.write_trajectory

    def write_then_fail(traj, path):
        calls.append(path)
        if len(calls) == 2:
            raise OSError("disk full (stand-in)")
        return real(traj, path)

    monkeypatch.setattr(service, "write_trajectory", write_then_fail)
    r = client.post("/api/save", json=body("w1", "w2", options={**SMALL, "writing_speed": 0.12}))
    assert r.status_code == 500 and r.json()["error"] == "cannot write the files: disk full (stand-in)"
    assert len(calls) == 2
    assert {f: (out / f).read_bytes() for f in files(out)} == before


def test_concurrent_plans_are_all_answered_and_equal_to_one_at_a_time(client):
    reference = client.post("/api/plan", json=body("c")).json()["plans"][0]["path"]["xy"]
    with ThreadPoolExecutor(4) as pool:
        answers = list(pool.map(lambda n: client.post("/api/plan", json=body(n)), ["k1", "k2", "k3", "k4"]))
    for name, r in zip(["k1", "k2", "k3", "k4"], answers):
        assert r.status_code == 200, r.text
        (plan,) = r.json()["plans"]
        assert plan["name"] == name and plan["path"]["xy"] == reference


def test_the_server_answers_while_a_plan_runs_and_runs_one_plan_at_a_time(tmp_path):
    release, entered = threading.Event(), threading.Semaphore(0)
    running, most = [0], [0]
    lock = threading.Lock()

    def slow_planner(chars, options, names):
        with lock:
            running[0] += 1
            most[0] = max(most[0], running[0])
        entered.release()
        release.wait(timeout=30)
        with lock:
            running[0] -= 1
        raise PlanCheckError(f"{names[0]}: stand-in planner")

    srv = PadServer(PadService(tmp_path, PlanOptions(), planner=slow_planner), "127.0.0.1", 0).start()
    try:
        with (
            httpx.Client(base_url=srv.base_url, headers={TOKEN_HEADER: srv.token}, timeout=60) as c,
            ThreadPoolExecutor(3) as pool,
        ):
            futures = [pool.submit(c.post, "/api/plan", json=body(n)) for n in ("p1", "p2", "p3")]
            assert entered.acquire(timeout=30)  # one plan is inside the planner ...
            assert c.get("/api/config").status_code == 200  # ... and the server still answers
            assert all(not f.done() for f in futures)
            release.set()
            results = [f.result() for f in futures]
    finally:
        srv.stop()
    assert [r.status_code for r in results] == [422] * 3
    assert all("stand-in planner" in r.json()["error"] for r in results)
    assert most[0] == 1  # the lock: never two plans at once


def test_flights_of_similar_length_are_padded_to_one_simulation_size():
    from jaxcalli.pad.service import FLIGHT_BUCKET_S, bucketed_flight_options
    from jaxcalli.sim import FlightOptions, reference_from_trajectory

    class Still:  # what reference_from_trajectory reads of a plan
        def __init__(self, duration):
            self.duration = duration

        def position(self, t):
            return np.zeros((len(t), 3))

        velocity = acceleration = position

    base = FlightOptions(figures=False)
    counts = []
    for d in (20.9, 23.456, 26.0):
        options = bucketed_flight_options([d], base)
        assert options.hover_after_s >= base.hover_after_s
        counts.append(reference_from_trajectory(Still(d), options)[0].shape[0])
    assert counts[0] == counts[1] == counts[2] and counts[0] % round(FLIGHT_BUCKET_S * base.rate_hz) == 0
    longer = bucketed_flight_options([40.0], base)
    assert reference_from_trajectory(Still(40.0), longer)[0].shape[0] > counts[0]
