"""The ground-station page in a real headless browser (Debian's chromium driven by Playwright)
during lockstep `froshe explore --web` runs, and its replay; the server's refusals over HTTP."""
from __future__ import annotations

import json
import os
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as M

from ground_station.replay import Replay
from ground_station.web.server import LiveFeed, WebServer
from missions.map_picture import CLASS_COLOURS, MapFrame
from tests.sitl_harness import Run

REPO = Path(__file__).resolve().parents[1]
CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
needs_browser = pytest.mark.skipif(not CHROMIUM.exists() and not os.environ.get("CI"),
                                   reason="Debian's chromium is not installed (.ci/run installs it)")


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright      # a [test] dependency: never skipped
    with sync_playwright() as p, tempfile.TemporaryDirectory() as profile:
        context = p.chromium.launch_persistent_context(profile, executable_path=str(CHROMIUM), headless=True,
                                                       args=CHROMIUM_ARGS, viewport={"width": 1400, "height": 860})
        yield context
        context.close()


def _open(browser, url):
    page = browser.new_page()
    page.on("dialog", lambda d: d.accept())                     # the abort buttons ask first
    page.goto(url)
    page.wait_for_selector("#vehicles tbody tr")
    return page


WAITING = """[...document.querySelectorAll('#vehicles tbody td.state')].map(c => c.textContent).join()
             === 'wait start,wait start,wait start'"""


def _table(page) -> list[str]:
    return page.eval_on_selector_all("#vehicles tbody tr td.state", "cells => cells.map(c => c.textContent)")


def _shown_pct(page) -> float:
    return float(page.inner_text("#explored").split()[0])


@pytest.fixture(scope="module")
def watched_run(browser, tmp_path_factory):
    """3 UAVs over the 1600 m^2 grass, controls on, paced 4x: the page is watched from Start
    to the end, and vehicle 2 is aborted from its button once it explores."""
    out = tmp_path_factory.mktemp("web") / "run"
    run = Run(["-m", "froshe_flight.cli", "explore", "--world", "grass", "--area", "1600", "--vehicles", "3",
               "--seed", "0", "--web-control", "--web-port", "0", "--pace", "4", "--out", str(out)])
    page = _open(browser, run.url())
    seen = {"rows_at_start": len(_table(page)), "states": [[] for _ in range(3)], "aborted_at": None}
    page.wait_for_function(WAITING)
    seen["waiting"] = _table(page)
    page.click("#start")
    deadline = time.monotonic() + 150

    def note(states):
        for i, s in enumerate(states):
            if not seen["states"][i] or seen["states"][i][-1] != s:
                seen["states"][i].append(s)
    while time.monotonic() < deadline:
        states = _table(page)
        note(states)
        if seen["aborted_at"] is None and states[2] == "explore" and _shown_pct(page) > 40:
            page.click('button[data-abort="2"]')
            seen["aborted_at"] = float(page.inner_text("#sim-time").split()[0])
        if page.inner_text("#phase").startswith("run ended"):
            break
        time.sleep(0.05)
    seen["final_pct"] = _shown_pct(page)
    seen["final_states"] = _table(page)
    note(seen["final_states"])
    page.close()
    assert run.finish() == 0, "\n".join(s for _, s in run.lines[-20:])
    seen["record"] = json.loads((out / "record.json").read_text())
    seen["out"] = out
    return seen


@needs_browser
def test_page_shows_the_fleet_follows_its_states_and_aborts_one_vehicle(watched_run):
    seen, rec = watched_run, watched_run["record"]
    assert seen["rows_at_start"] == 3 and seen["waiting"] == ["wait start"] * 3
    assert abs(seen["final_pct"] - 100 * rec["fleet"]["explored_fraction"]) <= 1.0
    for v, shown in zip(rec["vehicles"], seen["states"]):
        recorded = [t[2].replace("_", " ") for t in v["transitions"]]
        shown = [s for k, s in enumerate(shown) if k == 0 or s != shown[k - 1] and s != "arm"]
        shown = ["arm" if s == "wait start" else s for s in shown]
        it = iter(recorded)
        assert all(s in it for s in shown), (shown, recorded)          # in the record's order
        assert {"takeoff", "explore", "done"} <= set(shown), shown
    assert seen["final_states"] == ["done"] * 3
    # vehicle 2 aborted from the page: it went home and landed; the others explored on
    v2 = rec["vehicles"][2]
    abort = next(t for t in v2["transitions"] if t[2] == "abort")
    assert abort[1] == "explore" and abort[3].startswith("operator abort")
    assert abs(abort[0] - seen["aborted_at"]) < 2.0
    assert v2["final_state"] == "done" and v2["landed_at_end"] and not v2["armed_at_end"]
    assert {"t_s": pytest.approx(abort[0], abs=0.05), "action": "abort", "vehicle": 2} in \
        rec["fleet"]["operator_commands"]
    for v in rec["vehicles"][:2]:
        done_exploring = next(t for t in v["transitions"] if t[1] == "explore")
        assert done_exploring[2] == "return" and done_exploring[0] > abort[0] + 1.0
        assert v["landed_at_end"] and not v["armed_at_end"]
    assert rec["fleet"]["exploration_time_s"] is not None and rec["truth"]["collisions"] == 0


@needs_browser
def test_a_link_killed_mid_run_is_an_alert_within_2_s(browser, tmp_path):
    script = ("from pathlib import Path; from froshe_flight.harness.explore import ExploreOptions, run_explore; "
              "from ground_station.operator import WebOptions; "
              f"run_explore(ExploreOptions(world='grass', area_m2=1600, vehicles=3, seed=0, out=Path({str(tmp_path)!r}), "
              "cut_link_of=1, cut_link_at_s=25.0, web=WebOptions(port=0, control=True), pace=6.0))")
    run = Run(["-c", script])
    page = _open(browser, run.url())
    page.wait_for_function(WAITING)
    page.click("#start")
    cut_wall, _ = run.wait_for("link of vehicle 1 cut", timeout_s=60)
    page.wait_for_selector('#alerts li[data-kind="link"][data-vehicle="1"]', timeout=10_000)
    shown_wall = time.monotonic()
    text = page.inner_text('#alerts li[data-kind="link"]')
    page.close()
    assert run.finish() == 0
    assert shown_wall - cut_wall < 2.0, f"alert shown {shown_wall - cut_wall:.2f} s after the cut"
    rec = json.loads((tmp_path / "record.json").read_text())
    (alert,) = [a for a in rec["fleet"]["alerts"] if a["kind"] == "link"]
    assert alert["vehicle"] == 1 and 25.0 < alert["t_s"] <= 29.0 and "link lost" in text


@needs_browser
def test_replay_shows_the_recorded_run_and_its_final_map(watched_run, browser, tmp_path):
    out, rec = watched_run["out"], watched_run["record"]
    replay = Replay(out)
    replay.render_final_map(tmp_path / "again.png")                # from the replay alone
    assert np.array_equal(np.asarray(Image.open(out / "map.png")), np.asarray(Image.open(tmp_path / "again.png")))
    run = Run(["-m", "froshe_flight.cli", "replay", str(out), "--web-port", "0"])
    try:
        page = _open(browser, run.url())
        page.wait_for_selector("#replaybar:not([hidden])")
        page.wait_for_function("document.getElementById('phase').textContent === 'end of the recorded run'")
        assert abs(_shown_pct(page) - 100 * rec["fleet"]["explored_fraction"]) <= 0.05 + 1e-9   # one decimal
        assert _table(page) == ["done"] * 3
        served = page.evaluate("""async () => Array.from(new Uint8Array(await (await fetch(
            '/map.png?t=' + document.getElementById('slider').max)).arrayBuffer()))""")
        final = MapFrame.classes_of_png(bytes(served))
        assert np.array_equal(final, replay.classes_at(None))
        # the canvas shows those cells: sample cell centres off the overlays
        drawn = _canvas_cells(page, final, replay)
        assert drawn >= 0.98, f"{drawn:.1%} of sampled cells drawn in their class colour"
        mid = (replay.start_s + replay.end_s) / 2
        page.eval_on_selector("#slider", "(e, t) => { e.value = t; e.dispatchEvent(new Event('input')); }", mid)
        expected = replay.state(mid)
        page.wait_for_function(f"document.getElementById('sim-time').textContent === '{expected['t_s']:.1f} s'")
        assert _shown_pct(page) == pytest.approx(expected["explored_pct"], abs=0.05)
        assert expected["explored_pct"] < 100 * rec["fleet"]["explored_fraction"]
        page.close()
    finally:
        run.proc.terminate()
        run.finish(10)


def _segment_distance(p: np.ndarray, polylines) -> np.ndarray:
    """Distance from each point of p (k, 2) to the nearest segment of the polylines."""
    best = np.full(len(p), np.inf)
    for line in polylines:
        line = np.asarray(line, float).reshape(-1, 2)
        if len(line) == 1:
            line = np.vstack([line, line])
        a, b = line[:-1], line[1:]
        ab = b - a
        t = np.clip(np.einsum("pkd,kd->pk", p[:, None] - a[None], ab) / np.maximum((ab ** 2).sum(1), 1e-12), 0, 1)
        d = np.linalg.norm(p[:, None] - (a[None] + t[..., None] * ab[None]), axis=2)
        best = np.minimum(best, d.min(axis=1))
    return best


def _canvas_cells(page, classes, replay) -> float:
    """Share of sampled cells the canvas shows in their class colour: up to 100 cells of each
    class, away from the drawn tracks and area outline (0.6 m), the vehicles' marks (2.5 m) and
    the picture's frame."""
    state = replay.state(None)
    overlays = [t for t in state["tracks"] if t] + [np.vstack([replay.area, replay.area[:1]])]
    marks = [[v["pos"]] for v in state["vehicles"] if v["pos"]]           # triangle and label
    rng = np.random.default_rng(0)
    cells = []
    for c in np.unique(classes):
        ix, iy = np.nonzero(classes == c)
        centres = np.column_stack([replay.origin[0] + (ix + 0.5) * replay.res, replay.origin[1] + (iy + 0.5) * replay.res])
        inner = (ix > 1) & (iy > 1) & (ix < classes.shape[0] - 2) & (iy < classes.shape[1] - 2)   # off the frame
        clear = np.flatnonzero((_segment_distance(centres, overlays) > 0.6) & inner &
                               (_segment_distance(centres, marks) > 2.5 if marks else True))
        pick = rng.choice(clear, size=min(100, len(clear)), replace=False)
        cells += np.column_stack([ix[pick], iy[pick]]).tolist()
    cells = np.asarray(cells)
    # at least the explored cells (a run that found everything leaves unknown cells only on
    # the frame and under the overlays, and those are not sampled)
    assert len(cells) >= 50
    pixels = page.evaluate("""cells => {
        const c = document.getElementById('map'), ctx = c.getContext('2d');
        const s = window.frosheState, [nx, ny] = s.map.shape;
        const k = Math.min((c.width - 54) / ny, (c.height - 44) / nx);
        return cells.map(([ix, iy]) => Array.from(ctx.getImageData(46 + (iy + 0.5) * k, 8 + (nx - ix - 0.5) * k, 1, 1).data));
    }""", cells.tolist())
    colours = np.round(255 * np.asarray(CLASS_COLOURS))
    got = np.asarray(pixels)[:, :3]
    want = colours[classes[cells[:, 0], cells[:, 1]]]
    return float(np.mean(np.all(np.abs(got - want) <= 2, axis=1)))


def test_video_of_a_replay(watched_run, tmp_path):
    replay = Replay(watched_run["out"])
    n = replay.write_video(tmp_path / "run.gif", every_s=2.0)
    gif = Image.open(tmp_path / "run.gif")
    assert n == gif.n_frames == len(np.arange(replay.start_s, replay.end_s, 2.0)) + 1
    assert gif.width >= 600



def _states_are(*states) -> str:
    return ("[...document.querySelectorAll('#vehicles tbody td.state')].map(c => c.textContent).join()"
            f" === {','.join(states)!r}")


@needs_browser
def test_gs_page_over_udp_aborts_one_live_vehicle_while_the_other_explores_on(browser, tmp_path):
    """`froshe gs --web --web-control` against two `froshe sitl` vehicles on their real UDP
    ports (the session's private network), all at wall-clock pace: 400 m^2 of grass, the
    smallest world whose exploration (~8 s) outlasts the abort, so the whole run takes ~40 s."""
    world = ["--world", "grass", "--area", "400", "--seed", "0"]
    sitl = Run(["-m", "froshe_flight.cli", "sitl", "--vehicles", "2", *world, "--state-dir", str(tmp_path / "st")])
    try:
        sitl.wait_for("SITL running", timeout_s=30)
        gs = Run(["-m", "froshe_flight.cli", "gs", "--sitl", "2", *world, "--web-control", "--web-port", "0",
                  "--duration", "120", "--out", str(tmp_path / "gs")])
        page = _open(browser, gs.url())
        rows = len(_table(page))
        page.wait_for_function(_states_are("wait start", "wait start"), timeout=60_000)   # heard, healthy
        page.click("#start")
        page.wait_for_function(_states_are("explore", "explore"), timeout=60_000)
        page.click('button[data-abort="1"]')
        gs.wait_for("operator abort of vehicle 1", timeout_s=10)
        after_abort, deadline = [], time.monotonic() + 90
        while not page.inner_text("#phase").startswith("run ended"):
            assert time.monotonic() < deadline, page.inner_text("#phase")
            after_abort.append(_table(page)[0])
            page.wait_for_timeout(100)
        shown_pct, final_states = _shown_pct(page), _table(page)
        page.close()
        assert gs.finish(60) == 0, "\n".join(line for _, line in gs.lines[-20:])
    finally:
        sitl.proc.terminate()
        sitl.finish(20)
    rec = json.loads((tmp_path / "gs" / "record.json").read_text())
    assert rows == 2 and len(rec["vehicles"]) == 2
    assert abs(shown_pct - 100 * rec["fleet"]["explored_fraction"]) <= 1.0
    assert rec["completed"] and rec["fleet"]["explored_fraction"] >= 0.99 and final_states == ["done", "done"]
    v0, v1 = rec["vehicles"]
    abort = next(t for t in v1["transitions"] if t[2] == "abort")
    assert abort[1] == "explore" and abort[3].startswith("operator abort")
    assert [c["action"] for c in rec["fleet"]["operator_commands"]] == ["start", "abort"]
    assert v1["final_state"] == "done" and v1["outcome"] == "aborted, disarmed (operator abort -> RTL)"
    assert _last_said(tmp_path / "gs" / "vehicle1.tlog") == (False, M.MAV_LANDED_STATE_ON_GROUND)   # by the vehicle
    # vehicle 0 explored on, and finished the area alone
    assert "explore" in after_abort
    explored_until = next(t for t in v0["transitions"] if t[1] == "explore")
    assert explored_until[2] == "return" and explored_until[0] > abort[0] + 1.0
    assert v0["outcome"] == "landed and disarmed (over home)"
    assert _last_said(tmp_path / "gs" / "vehicle0.tlog") == (False, M.MAV_LANDED_STATE_ON_GROUND)


def _last_said(tlog: Path) -> tuple[bool, int]:
    """(armed, landed state) in the last HEARTBEAT and EXTENDED_SYS_STATE a vehicle sent."""
    log, last = mavutil.mavlink_connection(str(tlog)), {}
    while (msg := log.recv_match(type=["HEARTBEAT", "EXTENDED_SYS_STATE"])) is not None:
        last[msg.get_type()] = msg
    return bool(last["HEARTBEAT"].base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED), last["EXTENDED_SYS_STATE"].landed_state

# --- the server without a browser -------------------------------------------------------
def _server(control: bool):
    feed = LiveFeed()
    feed.publish({"t_s": 1.0, "vehicles": [{"id": 0}, {"id": 1}]}, b"png")
    server = WebServer(feed, port=0, control=control)
    server.start()
    return feed, server


def _post(url, body, headers=None):
    data = body if isinstance(body, bytes) else json.dumps(body).encode()
    req = urllib.request.Request(url + "api/command", data=data, method="POST",
                                 headers={"Content-Type": "application/json", **(headers or {})})
    try:
        with urllib.request.urlopen(req, timeout=5) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


def test_the_page_is_read_only_unless_control_was_enabled():
    feed, server = _server(control=False)
    try:
        status, body = _post(server.url, {"action": "abort_all"})
        assert status == 403 and "--web-control" in body["error"] and feed.drain() == []
        with urllib.request.urlopen(server.url + "api/state", timeout=5) as r:
            assert json.loads(r.read())["state"]["t_s"] == 1.0
    finally:
        server.stop()


def test_commands_are_checked_and_queued_for_the_run():
    feed, server = _server(control=True)
    try:
        assert _post(server.url, {"action": "abort", "vehicle": 1})[0] == 202
        assert _post(server.url, {"action": "start"})[0] == 202
        assert _post(server.url, {"action": "abort", "vehicle": 2}) == (400, {"error": "vehicle must be 0..1"})
        assert _post(server.url, {"action": "abort", "vehicle": True})[0] == 400
        assert _post(server.url, {"action": "land"})[0] == 400
        assert _post(server.url, b"{not json")[0] == 400
        assert _post(server.url, {"action": "start"}, {"Content-Type": "application/x-www-form-urlencoded"})[0] == 415
        assert _post(server.url, {"action": "start"}, {"Origin": "http://evil.example"})[0] == 403
        assert _post(server.url, {"action": "start"}, {"Host": "evil.example"})[0] == 421   # DNS rebinding
        assert feed.drain() == [{"action": "abort", "vehicle": 1}, {"action": "start"}]
    finally:
        server.stop()


def test_a_busy_port_is_a_one_line_error(tmp_path):
    from ground_station.web.server import WebServerError
    _, first = _server(control=False)
    try:
        second = WebServer(LiveFeed(), port=first.port)
        with pytest.raises(WebServerError, match=f"127.0.0.1:{first.port}"):
            second.start()
    finally:
        first.stop()


def test_alerts_come_from_what_the_ground_station_hears():
    """Vehicles seen only through their MAVLink links: leaving OFFBOARD for POSCTL with no
    failsafe (HEARTBEAT status ACTIVE, nothing announced) is a pilot, at once; for LAND right
    after PX4's geofence warning a failsafe; the battery below PX4's 15 %; its own warnings; a lost link, and its return."""
    from froshe_flight.clock import SimClock
    from froshe_flight.frames import GeoOrigin
    from froshe_flight.mavlink.link import LinkKind, MavlinkLink
    from froshe_flight.mavlink.transport import MemoryTransport
    from ground_station.alerts import AlertWatcher
    from ground_station.coordinator import Coordinator
    from missions.link import LockstepLink
    from missions.mission import LINK_LOST_S, OFFBOARD_MODE, Mission, MissionConfig, State
    from missions.strategies import make_strategy

    clock = SimClock(250)
    origin = GeoOrigin(47.0, 8.0, 400.0)
    area = np.array([[0, 0], [20, 0], [20, 20], [0, 20]], float)
    latlon = np.array([origin.to_geodetic(x, y, 0)[:2] for x, y in area])
    missions, vehicles = [], []
    for _ in range(2):
        ours, theirs = MemoryTransport.pair()
        missions.append(Mission(len(missions), LockstepLink(ours, clock), latlon, origin, MissionConfig(),
                                log=lambda s: None))
        vehicles.append(MavlinkLink(theirs, LinkKind.ONBOARD, 1, 1, clock))
    m, f = missions
    gs = Coordinator(missions, make_strategy("greedy", 2), log=lambda s: None)
    watch = AlertWatcher(missions, gs)
    armed = M.MAV_MODE_FLAG_SAFETY_ARMED | M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED

    def hear(*msgs, who=0, decide=False):
        for msg in msgs:
            vehicles[who].send(msg)
        for k, mission in enumerate(missions):
            for msg in mission.link.poll():              # what Mission.step reads, without flying
                mission._handle(msg)
            if decide and k == who:                      # the step's check of the vehicle's mode
                mission._not_ours(clock.time_s)
        return [(a.vehicle, a.kind, a.text) for a in watch.check(clock.time_s)]

    def heartbeat(main, sub=0):
        return M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, armed,
                                           (main << 16) | (sub << 24), M.MAV_STATE_ACTIVE, 3)

    for k, mission in enumerate(missions):             # both flown by the mission in OFFBOARD
        assert hear(heartbeat(6), who=k) == []
        mission.state = State.EXPLORE
        mission._expect(OFFBOARD_MODE)
    assert hear(heartbeat(3), decide=True) == [          # POSCTL, no failsafe: the pilot's, at once
        (0, "pilot", "pilot has control (POSCTL): the mission sends it nothing more; its batch goes to the others")]
    assert m.link.closed
    assert m.state == State.PILOT and m.record.pilot["mode_label"] == "POSCTL"
    assert hear(M.MAVLink_statustext_message(M.MAV_SEVERITY_CRITICAL, b"Geofence violated"), who=1) == \
        [(1, "vehicle", "vehicle says: Geofence violated")]
    assert hear(heartbeat(4, 6), who=1, decide=True) == [
        (1, "failsafe", "failsafe: the vehicle switched to AUTO.LAND (PX4: Geofence violated); "
                        "the mission's answer: follow")]
    assert f.state == State.LAND and not f.link.closed
    status = lambda pct: M.MAVLink_sys_status_message(0, 0, 0, 0, 16000, 0, pct, 0, 0, 0, 0, 0, 0)  # noqa: E731
    assert hear(status(40)) == []
    assert hear(status(14)) == [(0, "battery", "battery low: 14 %")]
    assert hear(status(13)) == []                         # once per level, as PX4 warns
    assert hear(M.MAVLink_statustext_message(M.MAV_SEVERITY_CRITICAL, b"Failsafe: offboard control lost")) == \
        [(0, "failsafe", "vehicle says: Failsafe: offboard control lost")]
    assert hear(M.MAVLink_statustext_message(M.MAV_SEVERITY_INFO, b"Takeoff detected")) == []
    for _ in range(clock.ticks(LINK_LOST_S + 0.1)):      # silent: three missed heartbeats
        clock.advance()
    gs.step(clock.time_s)                                 # the coordinator's link watch
    assert [a[:2] for a in hear()] == [(0, "link"), (1, "link")]
    for _ in range(clock.ticks(1.0)):
        clock.advance()
    hear(heartbeat(3))
    gs.step(clock.time_s)
    assert [(a.vehicle, a.kind, a.text) for a in watch.check(clock.time_s)] == \
        [(0, "link", "link back in POSCTL")]                     # vehicle 0 is the pilot's
    assert len(watch.alerts) == 8


def test_summary_says_what_it_means():
    from ground_station.report import summary_table
    v = {"vehicle": 0, "path_length_m": 12.0, "mode_time_s": {}, "final_state": "done",
         "setpoints": {"sent": 10, "clamped": 1, "refused": 0}}
    rec = {"vehicles": [v], "fleet": {"explored_fraction": 0.5, "exploration_time_s": None, "sim_time_s": 30.0},
           "truth": {"coverage_reachable": 0.5, "min_trunk_clearance_m": float("inf"), "collisions": 0,
                     "altitude_excursions": 0, "max_fence_excursion_m": 0.0}}
    text = summary_table(rec)
    assert "inf" not in text and "None" not in text and "RTF 0" not in text
    assert "no trunks" in text and "(target not reached)" in text
    row = text.splitlines()[1].split()
    assert row[2:4] == ["-", "-"]                         # a baseline has no collect/herd time
