"""The page in Debian's chromium, headless, driven by Playwright.

These tests fail (they are not skipped) when chromium cannot start.
"""

from __future__ import annotations

import json
import re
import struct
import time
from pathlib import Path

import pytest
from playwright.sync_api import expect

from bayesteach.models import MODELS
from bayesteach.web.screenshot import running_server, take_screenshot

# the model's own words (model.describe) and how sure
LEARNED = re.compile(r"^move (ball \d|the robot itself) to (\d+ mm|some distance) from ball \d, "
                     r"\d+ % sure$")


@pytest.fixture
def page(browser):
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    problems: list[str] = []
    page.on("pageerror", lambda exc: problems.append(f"page error: {exc}"))
    page.on("console", lambda m: problems.append(f"console {m.type}: {m.text}")
            if m.type == "error" else None)
    yield page
    page.close()
    assert problems == [], problems  # no script error, no CSP violation


def number(page, testid: str) -> float:
    return float(page.get_by_test_id(testid).text_content())


def posterior(page) -> dict[str, float]:
    """Every shown probability, read in one go: the page can redraw between separate reads
    (a frame arrives), and a sum across two frames is no distribution."""
    ids = [f"mov-{k}" for k in range(4)] + [f"wrt-{k}" for k in range(1, 4)]
    texts = page.evaluate(
        "ids => ids.map(id => document.querySelector(`[data-testid=\"p-${id}\"]`).textContent)",
        ids)
    return {k: float(v) for k, v in zip(ids, texts, strict=True)}


def robot_x(page) -> str:
    return page.locator("#room").get_attribute("data-robot-x")


def wait_until(predicate, timeout: float = 15.0):
    deadline = time.monotonic() + timeout
    while not (value := predicate()):
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {predicate}")
        time.sleep(0.05)
    return value


def set_speed(page, index: int) -> None:
    page.locator("#speed").evaluate(
        "(el, i) => { el.value = String(i); el.dispatchEvent(new Event('input')); }", index)


def test_teach_with_the_spacebar_then_watch_the_robot_do_it(page, server):
    page.goto(f"{server.base_url}/?seed=5&speed=4")
    mode = page.get_by_test_id("mode")
    count = page.get_by_test_id("signal-count")
    expect(mode).to_have_text("teaching")
    expect(count).to_have_text("0")
    expect(page.get_by_test_id("p-mov-0")).to_have_text(re.compile(r"^0\.\d{3}$"))
    prior = posterior(page)
    # before any press the belief is still near the prior (1/3 for the robot itself);
    # silence while the robot moves may already have moved it, the robot itself included
    # (its own way toward a ball is progress for "the robot itself to d from that ball"):
    # how far depends on how long the page took to show it (at speed 4, 0.333 -> 0.252 on a
    # loaded machine), so only "nothing is learned yet" is checked
    assert 0.0 < min(prior[f"mov-{j}"] for j in (0, 1, 2, 3))
    assert max(prior[f"mov-{j}"] for j in (0, 1, 2, 3)) < 0.5
    assert sum(prior[f"mov-{j}"] for j in (0, 1, 2, 3)) == pytest.approx(1, abs=2e-3)

    start_x = robot_x(page)
    wait_until(lambda: robot_x(page) != start_x)  # the robot moves on its own
    seen = [prior]
    for i in range(1, 5):
        page.keyboard.press("Space")
        expect(count).to_have_text(str(i))
        seen.append(posterior(page))
        page.wait_for_timeout(500)
    assert robot_x(page) != start_x
    assert seen[1] != seen[0] and seen[4] != seen[1]  # the posterior changes with rewards
    for p in seen:
        assert all(0.0 <= v <= 1.0 for v in p.values())
        assert sum(v for k, v in p.items() if k.startswith("mov")) == pytest.approx(1, abs=2e-3)
        assert sum(v for k, v in p.items() if k.startswith("wrt")) == pytest.approx(1, abs=2e-3)

    # holding the key down is one reward, not a burst (repeated keydowns are ignored)
    page.keyboard.down("Space")
    page.keyboard.down("Space")
    page.keyboard.down("Space")
    page.keyboard.up("Space")
    expect(count).to_have_text("5")
    # the on-screen button, as a touch screen would press it (not within 0.1 s: a double tap)
    page.wait_for_timeout(250)
    page.get_by_test_id("reward").click()
    expect(count).to_have_text("6")
    page.wait_for_timeout(300)
    assert count.text_content() == "6"

    # rewards while paused: the same moment rewarded again, read as "this is it"
    page.get_by_test_id("pause").click()
    expect(mode).to_have_text("paused")
    for i in (7, 8):
        # presses closer than 0.1 s are one (a double tap, web/limits.py): a person's pace
        page.wait_for_timeout(250)
        page.keyboard.press("Space")
        expect(count).to_have_text(str(i))
    page.get_by_test_id("pause").click()
    expect(mode).to_have_text("teaching")

    set_speed(page, 2)  # 1x, so that the execution can be watched
    expect(page.locator("#speed-out")).to_have_text("1×")
    page.get_by_test_id("finish").click()
    learned = page.get_by_test_id("learned")
    expect(learned).to_have_attribute("data-final", "true")
    assert LEARNED.match(learned.text_content()), learned.text_content()
    expect(mode).to_have_text("executing")
    # the execution's own clock is named; a random room is not the paper's Fig. 4
    expect(page.locator("#time-label")).to_have_text("execution t")
    expect(page.locator("#hint")).to_have_text(re.compile(r"from the room's start layout\.$"))
    x0 = robot_x(page)
    wait_until(lambda: robot_x(page) != x0, timeout=5)  # the robot performs the task
    expect(mode).to_have_text("executed", timeout=30_000)
    result = page.get_by_test_id("execution-result")
    expect(result).to_have_attribute("data-status", "done")
    assert re.search(r"done \(reached\): (the robot|ball \d) ended \d+ cm from ball \d",
                     result.text_content())
    assert "stored as session" in result.text_content()
    expect(page.get_by_test_id("reward")).to_be_disabled()
    expect(page.get_by_test_id("finish")).to_be_disabled()

    # the session is stored, listed, replayable and downloadable
    sid = int(re.search(r"stored as session (\d+)", result.text_content()).group(1))
    row = page.get_by_test_id(f"replay-{sid}")
    expect(row).to_be_visible()
    with page.expect_download() as info:
        page.locator(f"a[href='/api/sessions/{sid}/file']").click()
    lines = Path(info.value.path()).read_text(encoding="utf-8").splitlines()
    assert info.value.suggested_filename == f"bayesteach-session-{sid}.jsonl"
    assert json.loads(lines[0])["format"] == "bayesteach.session"
    assert sum(json.loads(x).get("event") == "signal" for x in lines) == 8
    set_speed(page, 8)  # 50x
    row.click()
    expect(mode).to_have_text("replay")
    expect(count).to_have_text("8", timeout=20_000)
    expect(learned).to_have_attribute("data-final", "true", timeout=20_000)
    assert LEARNED.match(learned.text_content())
    page.get_by_test_id("back-live").click()
    expect(mode).to_have_text("executed")


def test_arrange_the_room_before_the_first_reward(page, server):
    page.goto(f"{server.base_url}/?seed=8&layout=paper&speed=1")
    room = page.locator("#room")
    expect(room).to_have_attribute("data-layout", "paper")
    box = room.bounding_box()
    s = min((box["width"] - 56) / 3000, (box["height"] - 52) / 3000)

    def screen(x: float, y: float) -> tuple[float, float]:
        return box["x"] + 44 + x * s, box["y"] + 12 + (3000 - y) * s

    # drag ball 3 from (1550, 2550) to (2500, 2500)
    page.mouse.move(*screen(1550, 2550))
    page.mouse.down()
    page.mouse.move(*screen(2000, 2520), steps=5)
    page.mouse.move(*screen(2500, 2500), steps=5)
    page.mouse.up()
    expect(room).to_have_attribute("data-layout", "arranged")
    balls = json.loads(room.get_attribute("data-start-balls"))
    assert balls[2] == pytest.approx([2500, 2500], abs=15)
    assert balls[0] == [700.0, 2000.0] and balls[1] == [2300.0, 1000.0]

    # dropping a ball onto another one is refused, with a message, and changes nothing
    page.mouse.move(*screen(2500, 2500))
    page.mouse.down()
    page.mouse.move(*screen(2300, 1010), steps=8)
    page.mouse.up()
    expect(page.get_by_test_id("toast")).to_contain_text("overlap")
    assert json.loads(room.get_attribute("data-start-balls")) == balls

    # after the first reward the layout is fixed
    page.keyboard.press("Space")
    expect(page.get_by_test_id("signal-count")).to_have_text("1")
    page.mouse.move(*screen(700, 2000))
    page.mouse.down()
    page.mouse.move(*screen(500, 500), steps=5)
    page.mouse.up()
    page.wait_for_timeout(300)
    assert json.loads(room.get_attribute("data-start-balls")) == balls


def test_watch_a_simulated_teacher(page, server):
    page.goto(f"{server.base_url}/?seed=5&layout=paper&speed=30")
    mode = page.get_by_test_id("mode")
    expect(mode).to_have_text("teaching")
    page.locator("#watch-box summary").click()
    page.locator("#watch-mov").select_option("1")
    page.locator("#watch-wrt").select_option("3")
    page.locator("#watch-distance").fill("40")
    page.get_by_test_id("watch").click()
    expect(mode).to_have_text("watching")
    expect(page.get_by_test_id("reward")).to_be_disabled()
    expect(page.locator("#hint")).to_contain_text("move ball 1 to 40 cm from ball 3")
    count = page.get_by_test_id("signal-count")
    wait_until(lambda: int(count.text_content()) >= 2, timeout=20)  # presses as they happen
    assert posterior(page)["mov-1"] > 0.3
    # the spacebar does nothing while the simulated teacher teaches (paused: presses the
    # teacher made before the pause may still be on their way to the page)
    page.get_by_test_id("pause").click()
    page.wait_for_timeout(1500)
    n = int(count.text_content())
    page.keyboard.press("Space")
    page.wait_for_timeout(300)
    assert int(count.text_content()) == n


def test_screenshot_mid_teaching(browser, server, tmp_path):
    out = take_screenshot(tmp_path / "teaching.png", base_url=server.base_url, browser=browser,
                          speed=30, rewards=3)
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", data[16:24])
    assert width == 1440 and height >= 900 and len(data) > 50_000


@pytest.fixture(scope="module")
def progress_server(tmp_path_factory):
    """A server whose tabs learn with the ``progress`` model (whatever the default is)."""
    with running_server(tmp_path_factory.mktemp("progress") / "sessions.db",
                        model="progress") as url:
        yield url


def test_the_page_says_when_the_robot_pauses_for_a_reward(page, progress_server):
    """Its goals done, the robot holds still a moment for a late press, and the page says so
    (a person who sees it stop would think it stuck: the browser trial of 2026-12-21).
    Checked every frame: at speed 2 the pause lasts 0.75 s."""
    page.goto(f"{progress_server}/?seed=5&layout=paper&speed=2")
    plan = page.get_by_test_id("plan")
    expect(plan).to_contain_text("Doing now: ")
    expect(plan).not_to_contain_text("pausing")
    page.wait_for_function("() => document.querySelector('[data-testid=plan]').textContent"
                           ".includes('— done, pausing a moment for your reward')",
                           polling="raf", timeout=60_000)
    # and it goes on: the next decision's words replace the pause
    page.wait_for_function("() => !document.querySelector('[data-testid=plan]').textContent"
                           ".includes('pausing')", polling="raf", timeout=30_000)


def test_the_separation_curve_and_the_press_reading_render(page, progress_server):
    page.goto(f"{progress_server}/?seed=5&layout=paper&speed=2")
    expect(page.get_by_test_id("mode")).to_have_text("teaching")
    expect(page.get_by_test_id("model")).to_have_value("progress")
    options = page.locator("#model option").all_text_contents()
    assert set(MODELS) <= set(options)
    model = MODELS["progress"].for_balls(3)
    # a panel per task variable: bars for mov and wrt, a curve for the separation
    for name in model.task_names:
        expect(page.get_by_test_id(f"panel-{name}")).to_be_visible()
    expect(page.get_by_test_id("p-mov-0")).not_to_have_text("")
    curve = page.get_by_test_id("curve-separation")
    expect(curve).to_have_attribute("data-points", str(len(model.separations)))
    peak0 = float(curve.get_attribute("data-peak"))
    assert peak0 < 0.1
    expect(page.get_by_test_id("plan")).to_contain_text("Doing now: ")
    count = page.get_by_test_id("signal-count")
    for i in (1, 2, 3):
        page.wait_for_timeout(700)
        page.keyboard.press("Space")
        expect(count).to_have_text(str(i))
    reading = page.get_by_test_id("reading")
    expect(reading).to_have_text(re.compile(r"^Reward 3 read as: [a-z]+ \d+ %(, [a-z]+ \d+ %)*$"))
    words = {w for w in re.findall(r"([a-z]+) \d+ %", reading.text_content())}
    assert words <= set(model.type_names)
    assert "given " in page.locator("#given-separation").text_content()
    wait_until(lambda: float(curve.get_attribute("data-peak")) != peak0)
    learned = page.get_by_test_id("learned")
    assert LEARNED.match(learned.text_content().removeprefix("so far: ")), \
        learned.text_content()
    # the curve marks the learned distance, the number the learned line says (one number
    # on the page, not a banner's and a peak's)
    mm = re.search(r"(\d+) mm", learned.text_content())
    if mm:
        wait_until(lambda: curve.get_attribute("data-learned"))
        assert abs(float(curve.get_attribute("data-learned")) - int(mm.group(1))) <= 25.0


def test_teaching_through_the_camera_shows_its_view(page, tmp_path):
    # serve --camera synthetic: the page shows the camera's view with the tracked world drawn
    # on it, the room cannot be redrawn, and Space rewards as in the simulated room
    from .conftest import server_process

    with server_process(tmp_path / "cam.db", "--camera", "synthetic") as (srv, _):
        page.goto(srv.base_url + "/")
        expect(page.get_by_test_id("mode")).to_have_text("teaching")
        view = page.get_by_test_id("camera")
        expect(view).to_be_visible()
        wait_until(lambda: view.evaluate("img => img.naturalWidth") > 0)
        assert view.evaluate("img => [img.naturalWidth, img.naturalHeight]") == [1280, 720]
        expect(page.locator("#camera-caption")).to_contain_text("synthetic camera, sim robot")
        expect(page.locator("#new-room")).to_be_disabled()
        expect(page.locator("#paper-room")).to_be_disabled()
        page.wait_for_timeout(1500)
        page.keyboard.press("Space")
        expect(page.get_by_test_id("signal-count")).to_have_text("1")
        page.goto("about:blank")   # the page stops asking for frames before the server stops


def force_confident_from(page, signal: int, until: int | None = None) -> None:
    """Route the page's websocket through the test: from reward ``signal`` on (to ``until``),
    the server's learned task is marked ``confident``, in the reward's message and in the
    frames' beliefs after it (the banner shows; no model has to get there)."""
    last = until if until is not None else 10**9
    seen = {"n": 0}

    def route(ws):
        server = ws.connect_to_server()

        def from_server(message):
            if isinstance(message, str) and ('"signal"' in message or '"belief"' in message):
                msg = json.loads(message)
                if msg.get("type") == "signal" and msg.get("report"):
                    seen["n"] = msg["report"]["signal"]
                learned = msg.get("learned") if msg.get("type") == "signal" else \
                    (msg.get("belief") or {}).get("learned")
                if learned and signal <= seen["n"] <= last:
                    learned["confident"] = True
                    message = json.dumps(msg)
            ws.send(message)

        server.on_message(from_server)

    page.route_web_socket(re.compile(r"/ws(\?|$)"), route)


# every frame: the banner's state and where the learned card and the first panels are
RECORD_TOPS = """() => {
  window.__tops = [];
  const top = (el) => el.getBoundingClientRect().top + window.scrollY;
  const frame = () => {
    window.__tops.push([document.getElementById("confident").dataset.confident,
      top(document.querySelector(".learned-card")), top(document.getElementById("panels"))]);
    requestAnimationFrame(frame);
  };
  frame();
}"""


@pytest.mark.parametrize("width", [1400, 800])
def test_the_confidence_banner_moves_nothing_when_it_appears(browser, server, width):
    # the trial (docs/trial/2026-12-15b_task1_confident.png): "I think you want: ..." pushed
    # the right column down as it appeared, so the bars the teacher was watching jumped
    page = browser.new_page(viewport={"width": width, "height": 950})
    try:
        force_confident_from(page, 3)
        page.goto(f"{server.base_url}/?seed=5&layout=paper&speed=2")
        expect(page.get_by_test_id("mode")).to_have_text("teaching")
        banner = page.get_by_test_id("confident")
        expect(banner).to_be_visible()  # the robot's status until it is sure
        expect(banner).to_have_attribute("data-confident", "false")
        expect(banner).to_contain_text("Not sure yet")
        page.evaluate(RECORD_TOPS)
        count = page.get_by_test_id("signal-count")
        for i in (1, 2, 3):
            page.wait_for_timeout(300)
            page.keyboard.press("Space")
            expect(count).to_have_text(str(i))
        expect(banner).to_have_attribute("data-confident", "true")
        expect(banner).to_contain_text(re.compile(r"I think you want: move .+\. ?Press to confirm"))
        page.wait_for_timeout(300)
        tops = page.evaluate("window.__tops")
        sure = [t[0] == "true" for t in tops]
        flip = sure.index(True)
        assert flip > 0 and all(sure[flip:]), [t for t in tops[flip:] if t[0] != "true"][:5]
        before, after = tops[flip - 1], tops[flip]
        assert after[1:] == before[1:], (before, after)   # the frame it appeared: nothing moved
        assert {t[1] for t in tops} == {tops[0][1]}       # the learned card never moved
    finally:
        page.close()


def test_the_banner_does_not_flicker_when_the_robot_is_just_sure(browser, server):
    # the third trial: "I think you want: ..." came and went from one frame to the next
    # while the odds hovered about 20x; it now stays 2 s of session time after the last
    # confident moment (for the same guess), then gives way to the robot's status
    page = browser.new_page(viewport={"width": 1400, "height": 950})
    held: dict = {}

    def route(ws):      # reward 2: sure; after it: the same guess, just short of sure
        srv = ws.connect_to_server()

        def from_server(message):
            if isinstance(message, str) and ('"signal"' in message or '"belief"' in message):
                msg = json.loads(message)
                sig = msg.get("type") == "signal" and msg.get("report")
                learned = msg.get("learned") if msg.get("type") == "signal" else \
                    (msg.get("belief") or {}).get("learned")
                if sig and msg["report"]["signal"] == 2 and learned:
                    learned["confident"] = True
                    held.update(learned)
                elif learned and held:
                    learned.update({**held, "confident": False})
                message = json.dumps(msg)
            ws.send(message)

        srv.on_message(from_server)

    try:
        page.route_web_socket(re.compile(r"/ws(\?|$)"), route)
        page.goto(f"{server.base_url}/?seed=5&layout=paper&speed=1")
        expect(page.get_by_test_id("mode")).to_have_text("teaching")
        banner = page.get_by_test_id("confident")
        count = page.get_by_test_id("signal-count")
        for i in (1, 2):
            page.wait_for_timeout(300)
            t_press = float(page.get_by_test_id("time").text_content())
            page.keyboard.press("Space")
            expect(count).to_have_text(str(i))
        expect(banner).to_have_attribute("data-confident", "true")
        # the last confident frame: after the press (its reply may come a few frames later,
        # while the model updates and the robot decides)
        t_sure = float(banner.get_attribute("data-sure-at"))
        assert t_sure >= t_press
        # reward 3: not confident any more (300 ms on, as the others: presses closer than
        # MERGE_PRESS_S to the last count once, and the reply to press 2 can come sooner)
        page.wait_for_timeout(300)
        page.keyboard.press("Space")
        expect(count).to_have_text("3")
        t3 = float(page.get_by_test_id("time").text_content())
        if t3 - t_sure < 1.5:                  # still within the hold: shown
            expect(banner).to_have_attribute("data-confident", "true")
        expect(banner).to_have_attribute("data-confident", "false", timeout=10_000)
        assert float(page.get_by_test_id("time").text_content()) - t_sure >= 1.9
        expect(banner).to_contain_text("Not sure yet")
    finally:
        page.close()


def test_the_room_shows_the_guess_the_banner_asks_to_confirm(browser, server):
    # the trial of 2026-12-21: "I think you want: move ball 1 to 331 mm from ball 2. Press to
    # confirm" while the room showed no circle; a teacher could not see what 331 mm meant
    page = browser.new_page(viewport={"width": 1400, "height": 950})
    try:
        force_confident_from(page, 2)
        page.goto(f"{server.base_url}/?seed=5&layout=paper&speed=2")
        expect(page.get_by_test_id("mode")).to_have_text("teaching")
        room, banner = page.locator("#room"), page.get_by_test_id("confident")
        count = page.get_by_test_id("signal-count")
        page.wait_for_timeout(300)
        page.keyboard.press("Space")
        expect(count).to_have_text("1")
        expect(banner).to_have_attribute("data-confident", "false")
        expect(room).to_have_attribute("data-guess", "")
        page.wait_for_timeout(300)
        page.keyboard.press("Space")
        expect(count).to_have_text("2")
        expect(banner).to_have_attribute("data-confident", "true")
        words = banner.text_content()
        wrt = re.search(r"from ball (\d)", words).group(1)
        d = re.search(r"to (\d+) mm", words).group(1)
        guess = room.get_attribute("data-guess")
        g_wrt, g_d = guess.split(":")
        assert g_wrt == wrt and abs(int(g_d) - int(d)) <= 1, (guess, words)
    finally:
        page.close()


def test_nearby_reward_labels_do_not_overlap(page, server):
    # the trial: rewards given close together had their numbers ("10", "11") drawn on top of
    # each other; now each is placed where no other label is, next to its own marker
    page.goto(f"{server.base_url}/?seed=5&layout=paper&speed=2")
    expect(page.get_by_test_id("mode")).to_have_text("teaching")
    count = page.get_by_test_id("signal-count")
    page.wait_for_timeout(600)
    page.keyboard.press("Space")
    expect(count).to_have_text("1")
    page.get_by_test_id("pause").click()  # the same moment rewarded again: the same spot
    for i in range(2, 8):
        page.wait_for_timeout(250)
        page.keyboard.press("Space")
        expect(count).to_have_text(str(i))
    room = page.locator("#room")
    expect(room).to_have_attribute("data-reward-labels", re.compile(r'"n":7\b'))
    labels = json.loads(room.get_attribute("data-reward-labels"))
    assert [b["n"] for b in labels] == list(range(1, 8))
    size = room.bounding_box()
    for b in labels:
        assert 0 <= b["x"] and b["x"] + b["w"] <= size["width"]
        assert 0 <= b["y"] and b["y"] + b["h"] <= size["height"]
        # near its marker: the box's nearest point within 30 px of the marker's centre
        dx = max(b["x"] - b["mx"], 0, b["mx"] - (b["x"] + b["w"]))
        dy = max(b["y"] - b["my"], 0, b["my"] - (b["y"] + b["h"]))
        assert (dx * dx + dy * dy) ** 0.5 <= 30, b
    spot = (labels[1]["mx"], labels[1]["my"])
    assert [(b["mx"], b["my"]) for b in labels[1:]] == [spot] * 6  # 2-7: all while paused

    def intersect(a, b):
        return (a["x"] < b["x"] + b["w"] and b["x"] < a["x"] + a["w"]
                and a["y"] < b["y"] + b["h"] and b["y"] < a["y"] + a["h"])

    clashes = [(a["n"], b["n"]) for i, a in enumerate(labels) for b in labels[i + 1:]
               if intersect(a, b)]
    assert clashes == []
