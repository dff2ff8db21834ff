// bayesteach teaching page: one WebSocket per tab (protocol: bayesteach/web/protocol.py).
// Plain JavaScript, no libraries; every chart is drawn by hand on a canvas.
"use strict";

(() => {
  // ---- constants ----------------------------------------------------------------------
  // the paper's colours, as in bayesteach.viz: ball 1 red, 2 green, 3 blue; robot dark grey
  const BALL_COLORS = ["#d62728", "#2ca02c", "#1f77b4", "#ff7f0e", "#9467bd", "#8c564b",
    "#e377c2", "#bcbd22", "#17becf"];
  const ROBOT_COLOR = "#404040";
  const REWARD_COLOR = "#f2b705";
  const SPEEDS = [0.25, 0.5, 1, 2, 4, 8, 16, 32, 50];
  const ballColor = (j) => (j === 0 ? ROBOT_COLOR : BALL_COLORS[(j - 1) % BALL_COLORS.length]);
  const $ = (id) => document.getElementById(id);
  const query = new URLSearchParams(location.search);

  // ---- state ----------------------------------------------------------------------------
  let ws = null;
  let connected = false;
  let hello = null;        // the last hello message (room, params, teachers...)
  let live = null;         // the live session's view
  let view = null;         // what is drawn: live, or a replay
  let speed = 1;
  let finishing = false;
  let drag = null;         // {ball, x, y, pending}
  let pausedForReplay = false;
  let firstHello = true;
  let chartsDirty = true;
  let lastChartDraw = 0;
  let lastAnim = performance.now();
  let refreshTimer = null;
  let pickedModel = null;  // the model picker's value: the model of the next room
  let panelKey = "";       // which panels are built (names and kinds)
  let bannerHeld = null;   // the last confident frame's guess {mov, wrt, d, guess} and time t
  let guessShown = null;   // the guess the banner shows {wrt, d}, drawn in the room (else null)
  const BANNER_HOLD_S = 2.0;
  let labelsShown = null;  // the reward labels last written to the room canvas's data-reward-labels

  // A view is everything the page draws: the room now, the trails, the rewards, the
  // reports after each reward, the distances over time, and the execution if any.
  function newView(info, kind) {
    const robot = info.robot;
    return {
      kind, room: info.room, params: info.params, n: info.params.n_balls,
      start: { robot, balls: info.balls },
      now: { t: info.t || 0, robot, balls: info.balls, held: info.held || 0 },
      trail: [[robot[0], robot[1]]],
      ballTrails: info.balls.map((b) => [[b[0], b[1]]]),
      rewards: [], reports: [], readings: [], dist: [], lastDistT: -Infinity,
      // the belief panels (bayesteach/web/belief.py): before any reward, and the latest
      prior: info.belief || null, belief: info.belief || null, plan: info.plan || null,
      model: info.model || null,
      learned: info.learned || null, final: false,
      execution: null, task: info.task || null, mode: info.mode || "teach",
      paused: !!info.paused, sessionId: null, replay: null, saved: 0, unsaved: 0,
    };
  }

  function applyState(v, s) {
    v.now = s;
    const tr = v.trail;
    const last = tr[tr.length - 1];
    if (Math.hypot(s.robot[0] - last[0], s.robot[1] - last[1]) > 8) tr.push([s.robot[0], s.robot[1]]);
    s.balls.forEach((b, j) => {
      const bt = v.ballTrails[j];
      const l = bt[bt.length - 1];
      if (Math.hypot(b[0] - l[0], b[1] - l[1]) > 8) bt.push([b[0], b[1]]);
    });
    if (s.t - v.lastDistT >= 0.2) {
      v.dist.push({ t: s.t, d: s.balls.map((b) => Math.hypot(b[0] - s.robot[0], b[1] - s.robot[1])) });
      v.lastDistT = s.t;
      chartsDirty = true;
    }
  }

  function applySignal(v, msg) {
    const rep = msg.report;
    v.reports.push(rep);
    v.rewards.push({ n: rep.signal, t: rep.t, x: msg.robot[0], y: msg.robot[1], accepted: rep.accepted });
    v.readings.push(msg.reading || []);
    if (msg.belief) v.belief = msg.belief;
    if (msg.plan) v.plan = msg.plan;
    if (msg.learned) v.learned = msg.learned;
    chartsDirty = true;
  }

  function lastAccepted(v) {
    for (let i = v.reports.length - 1; i >= 0; i--) if (v.reports[i].accepted) return v.reports[i];
    return null;
  }

  // interpolate a list of recorded states {t, robot, balls, held} at time t
  function stateAt(states, t) {
    if (t <= states[0].t) return states[0];
    const lastS = states[states.length - 1];
    if (t >= lastS.t) return lastS;
    let lo = 0;
    let hi = states.length - 1;
    while (hi - lo > 1) {
      const mid = (lo + hi) >> 1;
      if (states[mid].t <= t) lo = mid; else hi = mid;
    }
    const a = states[lo];
    const b = states[hi];
    const f = (t - a.t) / Math.max(b.t - a.t, 1e-9);
    let dh = b.robot[2] - a.robot[2];
    dh = Math.atan2(Math.sin(dh), Math.cos(dh));
    return {
      t,
      robot: [a.robot[0] + f * (b.robot[0] - a.robot[0]), a.robot[1] + f * (b.robot[1] - a.robot[1]),
        a.robot[2] + f * dh],
      balls: a.balls.map((p, j) => [p[0] + f * (b.balls[j][0] - p[0]), p[1] + f * (b.balls[j][1] - p[1])]),
      held: a.held,
    };
  }

  // ---- the connection -------------------------------------------------------------------
  function connect() {
    const proto = location.protocol === "https:" ? "wss" : "ws";
    const params = new URLSearchParams();
    for (const key of ["seed", "layout"]) if (query.has(key)) params.set(key, query.get(key));
    const qs = params.toString();
    const url = `${proto}://${location.host}/ws${qs ? `?${qs}` : ""}`;
    ws = new WebSocket(url);
    ws.onopen = () => { connected = true; updateControls(); };
    ws.onclose = () => { connected = false; updateControls(); };
    ws.onmessage = (event) => handle(JSON.parse(event.data));
  }

  function send(msg) {
    if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(msg));
  }

  function handle(msg) {
    switch (msg.type) {
      case "hello": onHello(msg); break;
      case "frame":
        if (!live) return;
        applyState(live, { t: msg.t, robot: msg.robot, balls: msg.balls, held: msg.held });
        live.paused = msg.paused;
        if (msg.plan) live.plan = msg.plan;
        if (msg.belief) {
          live.belief = msg.belief;
          live.learned = msg.belief.learned;
          if (view === live) { chartsDirty = true; updateBelief(live); }
        }
        if (view === live) setSpeed(msg.speed, false); // a replay keeps its own speed
        break;
      case "signal":
        if (!live) return;
        applySignal(live, msg);
        if (msg.stored === true) live.saved += 1;
        else if (msg.stored === false) {
          live.unsaved += 1;
          showStore({ saving: false, message: store.message || "this reward was not saved" });
        }
        updateSaved();
        if (msg.by === "you") flashReward();
        clearTimeout(refreshTimer);
        refreshTimer = setTimeout(refreshSessions, 500); // the store has it by then
        break;
      case "learned":
        live.learned = msg.learned;
        // the panels the answer was read from (the last frame's may be a moment older)
        if (msg.belief) {
          live.belief = msg.belief;
          if (view === live) { chartsDirty = true; updateBelief(live); }
        }
        live.final = true;
        live.sessionId = msg.session_id;
        refreshSessions();
        break;
      case "execution":
        finishing = false;
        live.execution = {
          states: msg.states, status: msg.status, separation: msg.separation_mm,
          error: msg.error_mm, learned: msg.learned, t: 0, trail: [], dist: [], done: false,
          lastDistT: -Infinity,
        };
        // nothing to perform (no distance learned yet): no execution to draw
        live.execution.still = !msg.states.length || msg.status === "not executable";
        if (live.execution.still) live.execution.done = true;
        chartsDirty = true;
        break;
      case "store":
        showStore(msg);
        break;
      case "error":
        if (drag && drag.pending) drag = null;
        finishing = false;
        toast(msg.message);
        break;
      default:
        break;
    }
    if (view && msg.type !== "frame") updateBelief(view);
    updateControls();
  }

  // the camera's view (serve --camera): refreshed while the server has a camera
  let cameraTimer = null;
  function showCamera(description) {
    const box = $("camera-view");
    box.hidden = !description;
    for (const id of ["new-room", "paper-room", "speed"]) $(id).disabled = !!description;
    if (!description) {
      if (cameraTimer) clearInterval(cameraTimer);
      cameraTimer = null;
      return;
    }
    $("camera-caption").textContent = `The room as the camera sees it (${description}): the tracked robot, balls and held ball drawn over it. Move the balls by hand.`;
    if (cameraTimer) return;
    const img = $("camera");
    let loading = false;
    const refresh = () => {
      if (loading || document.hidden) return;
      loading = true;
      const next = new Image();
      next.onload = () => { img.src = next.src; loading = false; };
      next.onerror = () => { loading = false; };
      next.src = `/camera.jpg?t=${Date.now()}`;
    };
    refresh();
    cameraTimer = setInterval(refresh, 200);
  }

  function onHello(msg) {
    hello = msg;
    showCamera(msg.camera);
    live = newView(msg, "live");
    if (msg.store) showStore(msg.store);
    $("room").dataset.layout = msg.layout;
    $("room").dataset.seed = String(msg.seed);
    $("room").dataset.startBalls = JSON.stringify(msg.balls);
    if (!view || view.kind === "live") view = live;
    finishing = false;
    drag = null;
    setSpeed(msg.speed, false);
    fillModels(msg);
    if (firstHello) {
      firstHello = false;
      fillWatchForm(msg);
      const q = Number(query.get("speed"));
      if (query.has("speed") && q > 0 && q <= msg.max_speed) setSpeed(q, true);
    }
    buildPanels(live);
    chartsDirty = true;
  }

  function fillModels(msg) {
    const sel = $("model");
    const names = msg.models || [msg.model];
    if (sel.options.length !== names.length || [...sel.options].some((o, i) => o.value !== names[i])) {
      sel.replaceChildren(...names.map((name) => new Option(name, name)));
    }
    pickedModel = msg.model;
    sel.value = msg.model;
    $("model-name").textContent = `(model: ${msg.model})`;
  }

  function pickModel(name) {
    pickedModel = name;
    // before the first reward the room restarts at once with the picked model
    if (live && live.mode === "teach" && !live.final && live.reports.length === 0 && name !== live.model) {
      send({ type: "new_room", layout: "same", model: name });
    } else if (live && name !== live.model) {
      toast(`the next room uses the model ${name}`, true);
    }
  }

  // ---- controls -------------------------------------------------------------------------
  function setSpeed(value, tell) {
    speed = value;
    let best = 0;
    SPEEDS.forEach((s, i) => { if (Math.abs(Math.log(s / value)) < Math.abs(Math.log(SPEEDS[best] / value))) best = i; });
    const slider = $("speed");
    if (document.activeElement !== slider) slider.value = String(best);
    $("speed-out").textContent = `${+value.toFixed(2)}×`;
    if (tell) send({ type: "speed", value });
  }

  function teachingLive() { return view === live && live && !live.final && !finishing; }
  function canDrag() {
    return view === live && live && live.mode === "teach" && !finishing
      && (live.reports.length === 0 || (live.final && (!live.execution || live.execution.done)));
  }

  function modeName() {
    if (!view) return "connecting…";
    if (view.kind === "replay") return "replay";
    if (!connected) return "disconnected";
    if (live.execution) return live.execution.done ? "executed" : "executing";
    if (finishing || live.final) return "finishing";
    if (live.paused) return "paused";
    return live.mode === "watch" ? "watching" : "teaching";
  }

  function updateControls() {
    const mode = modeName();
    const pill = $("mode");
    pill.textContent = mode;
    pill.className = `pill ${mode}`;
    $("reward").disabled = !(connected && teachingLive() && live.mode === "teach");
    $("finish").disabled = !(connected && teachingLive());
    $("pause").disabled = !(connected && teachingLive());
    $("pause").textContent = live && live.paused ? "Resume" : "Pause";
    $("back-live").classList.toggle("hidden", !(view && view.kind === "replay"));
    const hint = $("hint");
    if (view && view.kind === "replay") {
      hint.textContent = `Replaying stored session ${view.replay.id} at ${+speed.toFixed(2)}× speed.`;
    } else if (live && live.mode === "watch" && !live.final) {
      const t = live.task;
      hint.textContent = `A simulated ${hello.teacher} teacher is teaching: ${taskWords(t)}. Its rewards appear as amber squares.`;
    } else if (live && live.final) {
      hint.textContent = "Teaching is over. The robot performs what it learned, from the room's start layout"
        + ($("room").dataset.layout === "paper" ? " (paper Fig. 4)." : ".");
    } else {
      hint.innerHTML = "";
      hint.append("Press ", kbd("Space"), " (or the big button) whenever the robot does something right."
        + (canDrag() ? " Before the first reward you can drag the balls to arrange the room." : ""));
    }
    $("signal-count").textContent = String(view ? view.reports.length : 0);
  }

  function kbd(text) { const k = document.createElement("kbd"); k.textContent = text; return k; }

  function taskWords(t) {
    if (!t) return "";
    const what = t.mov === 0 ? "the robot itself" : `ball ${t.mov}`;
    return `move ${what} to ${(t.distance_mm / 10).toFixed(1).replace(/\.0$/, "")} cm from ball ${t.wrt}`;
  }

  function reward() {
    if ($("reward").disabled) return;
    send({ type: "reward" });
  }

  function flashReward() {
    const b = $("reward");
    b.classList.remove("flash");
    void b.offsetWidth; // restart the animation
    b.classList.add("flash");
  }

  // ---- is the session store being written? ----------------------------------------------
  let store = { saving: true, message: null };
  function showStore(state) {
    store = { saving: !!state.saving, message: state.message || null };
    const el = $("store-banner");
    if (store.saving) {
      el.classList.add("hidden");
      el.textContent = "";
    } else {
      el.textContent = `Rewards are NOT being saved: ${store.message || "the session store cannot be written"}. ` +
        "Teaching goes on, but this session will be lost; fix the store and restart the server.";
      el.classList.remove("hidden");
    }
    updateSaved();
  }

  function updateSaved() {
    const n = live ? live.saved : 0;
    $("saved-count").textContent = String(n);
    $("saved-count").parentElement.classList.toggle("unsaved", !!(live && live.unsaved) || !store.saving);
  }

  let toastTimer = null;
  function toast(text, info) {
    const el = $("toast");
    el.textContent = text;
    el.className = `toast show${info ? " info" : ""}`;
    clearTimeout(toastTimer);
    toastTimer = setTimeout(() => { el.className = "toast"; }, 4000);
  }

  function fillWatchForm(msg) {
    const teacher = $("watch-teacher");
    teacher.replaceChildren(...msg.teachers.map((name) => new Option(name, name, name === "shaping", name === "shaping")));
    const n = msg.params.n_balls;
    const mov = $("watch-mov");
    mov.replaceChildren(new Option("the robot", "0"));
    for (let j = 1; j <= n; j++) mov.append(new Option(`ball ${j}`, String(j)));
    const wrt = $("watch-wrt");
    wrt.replaceChildren();
    for (let j = 1; j <= n; j++) wrt.append(new Option(`ball ${j}`, String(j)));
    paperTask();
  }

  function paperTask() {
    const t = hello.paper_task;
    $("watch-mov").value = String(t.mov);
    $("watch-wrt").value = String(t.wrt);
    $("watch-distance").value = String(t.distance_mm / 10);
  }

  function bind() {
    const click = (id, fn) => $(id).addEventListener("click", (e) => { e.currentTarget.blur(); fn(e); });
    const withModel = (msg) => (pickedModel ? { ...msg, model: pickedModel } : msg);
    click("new-room", () => send(withModel({ type: "new_room", layout: "random" })));
    click("paper-room", () => send(withModel({ type: "new_room", layout: "paper" })));
    click("same-room", () => send(withModel({ type: "new_room", layout: "same" })));
    $("model").addEventListener("change", (e) => { e.target.blur(); pickModel(e.target.value); });
    click("pause", () => send({ type: "pause", paused: !live.paused }));
    click("finish", () => { if (!$("finish").disabled) { finishing = true; send({ type: "finish" }); updateControls(); } });
    click("watch-paper", paperTask);
    click("watch-start", () => {
      const cm = Number($("watch-distance").value);
      send(withModel({
        type: "watch", teacher: $("watch-teacher").value,
        task: { mov: Number($("watch-mov").value), wrt: Number($("watch-wrt").value), distance_mm: cm * 10 },
      }));
    });
    click("refresh", refreshSessions);
    click("back-live", backToLive);
    $("speed").addEventListener("input", (e) => setSpeed(SPEEDS[Number(e.target.value)], view === live));
    $("speed").addEventListener("change", (e) => e.target.blur());

    // the reward button: a touch or a click gives one reward (pointerdown, so it is instant);
    // the click that follows a pointer press is ignored, a keyboard "click" (detail 0) counts
    const rb = $("reward");
    rb.addEventListener("pointerdown", (e) => { e.preventDefault(); reward(); });
    rb.addEventListener("click", (e) => { if (e.detail === 0) reward(); rb.blur(); });
    // the spacebar: one reward per press; holding the key down is not a burst
    document.addEventListener("keydown", (e) => {
      if (e.code !== "Space" && e.key !== " ") return;
      const tag = e.target && e.target.tagName;
      if (tag === "INPUT" && e.target.type !== "range") return;
      if (tag === "SELECT" || tag === "TEXTAREA") return;
      e.preventDefault();
      if (e.repeat) return;
      reward();
    });
    document.addEventListener("keyup", (e) => {
      if (e.code === "Space" && !(e.target && ["INPUT", "SELECT", "TEXTAREA"].includes(e.target.tagName) && e.target.type !== "range")) e.preventDefault();
    });

    const room = $("room");
    room.addEventListener("pointerdown", onPointerDown);
    room.addEventListener("pointermove", onPointerMove);
    room.addEventListener("pointerup", onPointerUp);
    room.addEventListener("pointercancel", () => { drag = null; });
  }

  // ---- dragging balls before the first reward ----------------------------------------------
  function eventWorld(e) {
    const canvas = $("room");
    const r = canvas.getBoundingClientRect();
    const T = roomTransform(canvas, view.room);
    return T.inv((e.clientX - r.left) * T.dpr, (e.clientY - r.top) * T.dpr).concat([T]);
  }

  function ballNear(x, y, T) {
    const reach = Math.max(view.params.ball_radius * 1.8, (16 * T.dpr) / T.s);
    let best = -1;
    let bestD = reach;
    view.now.balls.forEach((b, j) => {
      const d = Math.hypot(b[0] - x, b[1] - y);
      if (d < bestD && view.now.held !== j + 1) { best = j; bestD = d; }
    });
    return best;
  }

  function clampToRoom(x, y) {
    const r = view.params.ball_radius;
    return [Math.min(Math.max(x, r), view.room[0] - r), Math.min(Math.max(y, r), view.room[1] - r)];
  }

  function onPointerDown(e) {
    if (!canDrag()) return;
    const [x, y, T] = eventWorld(e);
    const j = ballNear(x, y, T);
    if (j < 0) return;
    e.preventDefault();
    $("room").setPointerCapture(e.pointerId);
    drag = { ball: j + 1, x: view.now.balls[j][0], y: view.now.balls[j][1], pending: false, moving: true };
  }

  function onPointerMove(e) {
    const canvas = $("room");
    if (drag && drag.moving) {
      const [x, y] = eventWorld(e);
      [drag.x, drag.y] = clampToRoom(x, y);
      return;
    }
    if (view && canDrag()) {
      const [x, y, T] = eventWorld(e);
      canvas.style.cursor = ballNear(x, y, T) >= 0 ? "grab" : "default";
    } else {
      canvas.style.cursor = "default";
    }
  }

  function onPointerUp() {
    if (!drag || !drag.moving) return;
    drag.moving = false;
    drag.pending = true;
    send({ type: "move_ball", ball: drag.ball, x: Math.round(drag.x * 10) / 10, y: Math.round(drag.y * 10) / 10 });
  }

  // ---- replays of stored sessions ----------------------------------------------------------
  async function replaySession(id) {
    let data;
    try {
      const r = await fetch(`/api/sessions/${id}/replay`);
      if (!r.ok) throw new Error((await r.json()).detail || r.statusText);
      data = await r.json();
    } catch (err) {
      toast(`cannot replay session ${id}: ${err.message}`);
      return;
    }
    if (!data.states.length) { toast(`session ${id} has no states`); return; }
    if (data.truncated) {
      toast(`session ${id} is long: replaying its first ${data.reports.length} of ${data.total_signals} signals`, true);
    }
    const n = data.n_balls;
    const params = hello && hello.params.n_balls === n ? hello.params
      : { n_balls: n, robot_radius: 63.5, ball_radius: 35, ring_distance: 98.5, capture_radius: 25, dt: 0.05 };
    const first = data.states[0];
    const v = newView({
      room: data.room, params, robot: first.robot, balls: first.balls, held: first.held, t: first.t,
      belief: data.beliefs.length ? data.beliefs[0].belief : null, model: data.model,
      learned: null, task: data.meta.task || null, mode: "replay",
    }, "replay");
    // the signals the model read (the reports are theirs, in order)
    const rewards = data.signals.filter((s) => s.kind === "reward").slice(0, data.reports.length);
    v.replay = {
      id, data, rewards, t: first.t, si: 0, bi: 1, end: data.states[data.states.length - 1].t, done: false,
    };
    if (live && !live.paused && !live.final) { send({ type: "pause", paused: true }); pausedForReplay = true; }
    view = v;
    buildPanels(v);
    chartsDirty = true;
    updateControls();
    window.scrollTo({ top: 0, behavior: "smooth" });
  }

  function stepReplay(v, wallDt) {
    const rp = v.replay;
    if (rp.done) return;
    rp.t = Math.min(rp.t + wallDt * speed, rp.end);
    while (rp.si < rp.rewards.length && rp.rewards[rp.si].t <= rp.t) {
      const s = rp.rewards[rp.si];
      const rep = rp.data.reports[rp.si] || { signal: rp.si + 1, t: s.t, accepted: false };
      applySignal(v, { report: rep, robot: s.robot, balls: s.balls, held: s.held, reading: rp.data.readings[rp.si] });
      rp.si += 1;
    }
    // the belief as it was then: the latest one recorded up to now (and up to these signals)
    const bs = rp.data.beliefs;
    let changed = false;
    while (rp.bi < bs.length && bs[rp.bi].t <= rp.t && bs[rp.bi].signal <= rp.si) {
      v.belief = bs[rp.bi].belief;
      v.learned = v.belief.learned;
      rp.bi += 1;
      changed = true;
    }
    if (changed) chartsDirty = true;
    applyState(v, stateAt(rp.data.states, rp.t));
    if (rp.t >= rp.end) {
      rp.done = true;
      if (bs.length) v.belief = bs[bs.length - 1].belief;
      v.learned = rp.data.learned;
      v.final = true;
      chartsDirty = true;
    }
  }

  function backToLive() {
    view = live;
    buildPanels(live);
    if (pausedForReplay) { send({ type: "pause", paused: false }); pausedForReplay = false; }
    chartsDirty = true;
    updateControls();
  }

  async function refreshSessions() {
    let rows;
    try {
      const r = await fetch("/api/sessions");
      rows = await r.json();
    } catch (err) {
      return;
    }
    const body = $("sessions").tBodies[0];
    body.replaceChildren();
    if (!rows.length) {
      const tr = body.insertRow();
      const td = tr.insertCell();
      td.colSpan = 8;
      td.textContent = "no stored sessions yet: a session is stored from its first reward";
      td.className = "muted";
      return;
    }
    for (const s of rows.slice(0, 200)) {
      const tr = body.insertRow();
      const cell = (text, cls) => { const td = tr.insertCell(); td.textContent = text; if (cls) td.className = cls; return td; };
      cell(String(s.id), "num");
      cell(new Date(s.created).toLocaleString());
      cell(s.teacher || s.source);
      cell(s.meta.model || "");
      cell(s.task ? taskWords(s.task) : "");
      cell(String(s.n_signals), "num");
      const m = Math.floor(s.duration_s / 60);
      const sec = Math.round(s.duration_s - 60 * m);
      cell(`${m}:${String(sec).padStart(2, "0")}${s.ended ? "" : " (open)"}`, "num");
      const td = tr.insertCell();
      const b = document.createElement("button");
      b.textContent = "Replay";
      b.dataset.testid = `replay-${s.id}`;
      b.addEventListener("click", (e) => { e.currentTarget.blur(); replaySession(s.id); });
      const a = document.createElement("a");
      a.href = `/api/sessions/${s.id}/file`;
      a.textContent = "session file";
      a.setAttribute("download", `bayesteach-session-${s.id}.jsonl`);
      td.append(b, a);
    }
  }

  // ---- drawing: the room (paper Figs. 3 and 4) ---------------------------------------------
  function fitCanvas(canvas) {
    const dpr = window.devicePixelRatio || 1;
    const r = canvas.getBoundingClientRect();
    const w = Math.max(1, Math.round(r.width * dpr));
    const h = Math.max(1, Math.round(r.height * dpr));
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
    return dpr;
  }

  function roomTransform(canvas, room) {
    const dpr = window.devicePixelRatio || 1;
    const padL = 44 * dpr;
    const padB = 40 * dpr;
    const padT = 12 * dpr;
    const padR = 12 * dpr;
    const s = Math.min((canvas.width - padL - padR) / room[0], (canvas.height - padT - padB) / room[1]);
    const ox = padL;
    const oy = padT + room[1] * s;
    return {
      s, dpr, X: (x) => ox + x * s, Y: (y) => oy - y * s,
      inv: (px, py) => [(px - ox) / s, (oy - py) / s],
    };
  }

  function polyline(ctx, pts, T) {
    if (pts.length < 2) return;
    ctx.beginPath();
    ctx.moveTo(T.X(pts[0][0]), T.Y(pts[0][1]));
    for (let i = 1; i < pts.length; i++) ctx.lineTo(T.X(pts[i][0]), T.Y(pts[i][1]));
    ctx.stroke();
  }

  function drawRoom(v) {
    const canvas = $("room");
    const dpr = fitCanvas(canvas);
    const ctx = canvas.getContext("2d");
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    if (!v) return;
    const T = roomTransform(canvas, v.room);
    const [W, H] = v.room;
    const p = v.params;
    const font = (px, weight) => `${weight || ""} ${px * dpr}px system-ui, "DejaVu Sans", sans-serif`;

    // floor, grid every 500 mm, axes in metres
    ctx.fillStyle = "#fff";
    ctx.fillRect(T.X(0), T.Y(H), W * T.s, H * T.s);
    ctx.lineWidth = 1 * dpr;
    ctx.strokeStyle = "#eceef1";
    ctx.fillStyle = "#5f6670";
    ctx.font = font(12);
    for (let x = 0; x <= W + 1e-6; x += 500) {
      ctx.beginPath(); ctx.moveTo(T.X(x), T.Y(0)); ctx.lineTo(T.X(x), T.Y(H)); ctx.stroke();
      if (x % 1000 === 0) { ctx.textAlign = "center"; ctx.textBaseline = "top"; ctx.fillText(`${x / 1000}`, T.X(x), T.Y(0) + 6 * dpr); }
    }
    for (let y = 0; y <= H + 1e-6; y += 500) {
      ctx.beginPath(); ctx.moveTo(T.X(0), T.Y(y)); ctx.lineTo(T.X(W), T.Y(y)); ctx.stroke();
      if (y % 1000 === 0) { ctx.textAlign = "right"; ctx.textBaseline = "middle"; ctx.fillText(`${y / 1000}`, T.X(0) - 6 * dpr, T.Y(y)); }
    }
    ctx.textAlign = "center"; ctx.textBaseline = "top";
    ctx.fillText("x (m)", T.X(W / 2), T.Y(0) + 22 * dpr);
    ctx.save();
    ctx.translate(T.X(0) - 30 * dpr, T.Y(H / 2));
    ctx.rotate(-Math.PI / 2);
    ctx.textBaseline = "middle";
    ctx.fillText("y (m)", 0, 0);
    ctx.restore();
    ctx.strokeStyle = "#9aa0a8";
    ctx.lineWidth = 1.5 * dpr;
    ctx.strokeRect(T.X(0), T.Y(H), W * T.s, H * T.s);

    const ex = v.execution && !v.execution.still ? v.execution : null;
    const now = ex && ex.current ? ex.current : v.now;

    // the target: a dashed circle of radius d around WRT: the learned task while executing,
    // the guess the banner asks the teacher to confirm (so that they can see what "331 mm from
    // ball 2" means before pressing: the trial of docs/trial, 2026-12-21), and the simulated
    // teacher's task while it teaches (faint)
    const targets = [];
    if (ex && v.learned && v.learned.distance_mm) {
      targets.push({ wrt: v.learned.wrt, d: v.learned.distance_mm, solid: true });
    } else if (guessShown && v === live) {
      targets.push({ ...guessShown, solid: true });
    }
    if (!ex && v.task && v.mode === "watch") {
      targets.push({ wrt: v.task.wrt, d: v.task.distance_mm, solid: false });
    }
    canvas.dataset.guess = !ex && guessShown && v === live
      ? `${guessShown.wrt}:${guessShown.d.toFixed(0)}` : "";
    for (const target of targets) {
      const c = now.balls[target.wrt - 1];
      ctx.save();
      ctx.setLineDash([6 * dpr, 5 * dpr]);
      ctx.strokeStyle = ballColor(target.wrt);
      ctx.globalAlpha = target.solid ? 0.9 : 0.45;
      ctx.lineWidth = 1.5 * dpr;
      ctx.beginPath(); ctx.arc(T.X(c[0]), T.Y(c[1]), target.d * T.s, 0, 2 * Math.PI); ctx.stroke();
      ctx.restore();
    }

    const fade = ex ? 0.3 : 1;
    // ball paths (dotted) and start positions (hollow circles), as in Fig. 3
    const rb = Math.max(p.ball_radius * T.s, 9 * dpr);
    ctx.save();
    ctx.globalAlpha = fade;
    v.ballTrails.forEach((bt, j) => {
      ctx.setLineDash([2 * dpr, 4 * dpr]);
      ctx.strokeStyle = ballColor(j + 1);
      ctx.lineWidth = 2 * dpr;
      polyline(ctx, bt, T);
      ctx.setLineDash([]);
      ctx.lineWidth = 1.5 * dpr;
      ctx.beginPath(); ctx.arc(T.X(bt[0][0]), T.Y(bt[0][1]), rb, 0, 2 * Math.PI); ctx.stroke();
    });
    // the robot's path
    ctx.strokeStyle = ROBOT_COLOR;
    ctx.lineWidth = 1.6 * dpr;
    ctx.lineJoin = "round";
    polyline(ctx, v.trail, T);
    // rewards: squares where the robot was, numbered
    v.rewards.forEach((r) => {
      const sz = 11 * dpr;
      ctx.fillStyle = r.accepted ? REWARD_COLOR : "#fff";
      ctx.strokeStyle = "#000";
      ctx.lineWidth = 1.2 * dpr;
      ctx.fillRect(T.X(r.x) - sz / 2, T.Y(r.y) - sz / 2, sz, sz);
      ctx.strokeRect(T.X(r.x) - sz / 2, T.Y(r.y) - sz / 2, sz, sz);
    });
    ctx.restore();

    if (ex) {  // the execution's path (Fig. 4)
      ctx.strokeStyle = ROBOT_COLOR;
      ctx.lineWidth = 2 * dpr;
      polyline(ctx, ex.trail, T);
    }

    // balls
    now.balls.forEach((b, j) => {
      let [x, y] = b;
      if (drag && drag.ball === j + 1) [x, y] = [drag.x, drag.y];
      drawBall(ctx, T, x, y, j + 1, rb, dpr, drag && drag.ball === j + 1);
    });
    drawRobot(ctx, T, now.robot, p, dpr, now.held);
    // the rewards' numbers, last: over the robot and the balls, never hidden by them
    ctx.save();
    ctx.globalAlpha = fade;
    ctx.font = font(11.5, "600");
    ctx.textAlign = "center"; ctx.textBaseline = "middle";
    rewardLabels(v, ctx, T, canvas).forEach((b) => {
      if (b.leader) {  // a label pushed away from its marker: a thin line to it
        ctx.save();
        ctx.strokeStyle = "rgba(0,0,0,0.45)"; ctx.lineWidth = 1 * dpr;
        ctx.beginPath(); ctx.moveTo(b.mx, b.my);
        ctx.lineTo(Math.min(Math.max(b.mx, b.x), b.x + b.w), Math.min(Math.max(b.my, b.y), b.y + b.h));
        ctx.stroke();
        ctx.restore();
      }
      const cx = b.x + b.w / 2;
      const cy = b.y + b.h / 2 + 0.5 * dpr;
      ctx.lineWidth = 3 * dpr; ctx.strokeStyle = "#fff";
      ctx.strokeText(b.text, cx, cy);
      ctx.fillStyle = "#000";
      ctx.fillText(b.text, cx, cy);
    });
    ctx.restore();
  }

  // Where the rewards' numbers go (canvas pixels): next to their markers, up and to the right
  // if free, else the first free place of a few around the marker, then a little farther out
  // (greedy, in reward order). Free: no overlap with a label already placed nor, if it can be
  // helped, with another marker. Recomputed only when the rewards or the canvas change; the
  // boxes, in CSS pixels, are in the canvas's data-reward-labels.
  const LABEL_DIRS = [[1, -1], [1, 1], [-1, -1], [-1, 1], [1, 0], [-1, 0], [0, -1], [0, 1]];
  function rewardLabels(v, ctx, T, canvas) {
    const dpr = T.dpr;
    const key = `${v.rewards.length}|${canvas.width}x${canvas.height}|${T.s}`;
    if (!(v.labels && v.labels.key === key)) v.labels = { key, boxes: placeLabels(v, ctx, T, canvas) };
    const boxes = v.labels.boxes;
    if (boxes !== labelsShown) {
      labelsShown = boxes;
      const css = (z) => Math.round((z / dpr) * 10) / 10;
      canvas.dataset.rewardLabels = JSON.stringify(boxes.map((b) => ({
        n: b.n, x: css(b.x), y: css(b.y), w: css(b.w), h: css(b.h), mx: css(b.mx), my: css(b.my) })));
    }
    return boxes;
  }

  function placeLabels(v, ctx, T, canvas) {
    const dpr = T.dpr;
    const half = 5.5 * dpr;   // the marker's half size
    const gap = 1 * dpr;
    const h = 11 * dpr;
    const markers = v.rewards.map((r) => ({ x: T.X(r.x) - half, y: T.Y(r.y) - half, w: 2 * half, h: 2 * half }));
    const overlap = (a, b) => Math.max(0, Math.min(a.x + a.w, b.x + b.w) - Math.max(a.x, b.x))
      * Math.max(0, Math.min(a.y + a.h, b.y + b.h) - Math.max(a.y, b.y));
    const boxes = [];
    v.rewards.forEach((r, i) => {
      const text = String(r.n);
      const w = ctx.measureText(text).width + 3 * dpr;
      const mx = T.X(r.x);
      const my = T.Y(r.y);
      // other markers this label should keep off (not those on top of its own marker)
      const others = markers.filter((m, j) => j !== i && !overlap(m, markers[i]));
      let best = null;
      for (let ring = 0; ring < 3 && !(best && best.cost === 0); ring++) {
        for (const [ux, uy] of LABEL_DIRS) {
          const cx = mx + ux * (half + gap + w / 2 + ring * (w * 0.6 + 2 * dpr));
          const cy = my + uy * (half + gap + h / 2 + ring * (h + 2 * dpr));
          const box = { x: cx - w / 2, y: cy - h / 2, w, h };
          const outside = box.x < 0 || box.y < 0 || box.x + w > canvas.width || box.y + h > canvas.height;
          // a label hidden under another is the worst; then off the canvas; then on a marker
          const cost = 1e6 * boxes.reduce((c, b) => c + overlap(box, b), 0)
            + (outside ? 1e5 : 0) + others.reduce((c, m) => c + overlap(box, m), 0);
          if (!best || cost < best.cost) best = { ...box, cost, ring };
          if (cost === 0) break;
        }
      }
      boxes.push({ n: r.n, text, x: best.x, y: best.y, w, h, mx, my, leader: best.ring > 0 });
    });
    return boxes;
  }

  function drawBall(ctx, T, x, y, j, r, dpr, dragged) {
    ctx.save();
    ctx.beginPath();
    ctx.arc(T.X(x), T.Y(y), r, 0, 2 * Math.PI);
    ctx.fillStyle = ballColor(j);
    ctx.globalAlpha = dragged ? 0.7 : 1;
    ctx.fill();
    ctx.lineWidth = 1.2 * dpr;
    ctx.strokeStyle = "rgba(0,0,0,0.55)";
    if (dragged) ctx.setLineDash([3 * dpr, 3 * dpr]);
    ctx.stroke();
    ctx.fillStyle = "#fff";
    ctx.font = `700 ${Math.round(r * 1.25)}px system-ui, "DejaVu Sans", sans-serif`;
    ctx.textAlign = "center"; ctx.textBaseline = "middle";
    ctx.fillText(String(j), T.X(x), T.Y(y) + 0.5 * dpr);
    ctx.restore();
  }

  function drawRobot(ctx, T, pose, p, dpr, held) {
    const [x, y, h] = pose;
    const R = p.robot_radius * T.s;
    const cx = T.X(x);
    const cy = T.Y(y);
    const dirx = Math.cos(h);
    const diry = -Math.sin(h);   // the canvas's y points down
    // the acrylic ring in front of the robot: an arc around the ring point
    const L = p.ring_distance * T.s;
    const rr = Math.max((p.ball_radius + 10) * T.s, 9 * dpr);
    const ang = Math.atan2(diry, dirx);
    ctx.save();
    ctx.beginPath();
    ctx.arc(cx + L * dirx, cy + L * diry, rr, ang - 1.9, ang + 1.9);
    ctx.strokeStyle = held ? "#5b8fd6" : "#8fb3e0";
    ctx.lineWidth = 3 * dpr;
    ctx.lineCap = "round";
    ctx.stroke();
    // the body
    ctx.beginPath();
    ctx.arc(cx, cy, R, 0, 2 * Math.PI);
    ctx.fillStyle = ROBOT_COLOR;
    ctx.fill();
    ctx.lineWidth = 1.5 * dpr;
    ctx.strokeStyle = "#111";
    ctx.stroke();
    // the heading
    ctx.beginPath();
    ctx.moveTo(cx, cy);
    ctx.lineTo(cx + R * 0.95 * dirx, cy + R * 0.95 * diry);
    ctx.strokeStyle = "#fff";
    ctx.lineWidth = 2.2 * dpr;
    ctx.stroke();
    ctx.restore();
  }

  // ---- drawing: the charts (Figs. 5 and 6) -------------------------------------------------
  function niceStep(range, target) {
    const raw = range / Math.max(target, 1);
    const mag = 10 ** Math.floor(Math.log10(raw));
    const f = raw / mag;
    return (f <= 1 ? 1 : f <= 2 ? 2 : f <= 5 ? 5 : 10) * mag;
  }

  // axes and grid for one plot area; returns the data -> pixel transform
  function axes(ctx, box, xr, yr, opt) {
    const { dpr } = opt;
    const X = (x) => box.x + ((x - xr[0]) / (xr[1] - xr[0])) * box.w;
    const Y = (y) => box.y + box.h - ((y - yr[0]) / (yr[1] - yr[0])) * box.h;
    ctx.font = `${11.5 * dpr}px system-ui, "DejaVu Sans", sans-serif`;
    ctx.fillStyle = "#5f6670";
    ctx.strokeStyle = "#eceef1";
    ctx.lineWidth = 1 * dpr;
    const ys = opt.ystep || niceStep(yr[1] - yr[0], 4);
    for (let y = Math.ceil(yr[0] / ys) * ys; y <= yr[1] + 1e-9; y += ys) {
      ctx.beginPath(); ctx.moveTo(box.x, Y(y)); ctx.lineTo(box.x + box.w, Y(y)); ctx.stroke();
      if (opt.ylabels !== false) {
        ctx.textAlign = "right"; ctx.textBaseline = "middle";
        ctx.fillText(opt.yfmt ? opt.yfmt(y) : String(+y.toFixed(2)), box.x - 5 * dpr, Y(y));
      }
    }
    const xs = opt.xstep || niceStep(xr[1] - xr[0], opt.xticks || 5);
    ctx.textAlign = "center"; ctx.textBaseline = "top";
    for (let x = Math.ceil(xr[0] / xs) * xs; x <= xr[1] + 1e-9; x += xs) {
      ctx.fillText(String(+x.toFixed(2)), X(x), box.y + box.h + 4 * dpr);
    }
    ctx.strokeStyle = "#9aa0a8";
    ctx.beginPath();
    ctx.moveTo(box.x, box.y); ctx.lineTo(box.x, box.y + box.h); ctx.lineTo(box.x + box.w, box.y + box.h);
    ctx.stroke();
    if (opt.xlabel) {
      ctx.textAlign = "center"; ctx.textBaseline = "top";
      ctx.fillText(opt.xlabel, box.x + box.w / 2, box.y + box.h + 18 * dpr);
    }
    return { X, Y };
  }

  function drawEntropy(canvasId, v, panel) {
    const canvas = $(canvasId);
    if (!canvas) return;
    const dpr = fitCanvas(canvas);
    const ctx = canvas.getContext("2d");
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    if (!v) return;
    const name = panel.name;
    const maxBits = panel.max_entropy_bits;  // Posterior.max_entropy: the dashed line
    const pts = [];
    const prior = v.prior ? v.prior.panels.find((pn) => pn.name === name) : null;
    if (prior) pts.push([0, prior.entropy_bits, true]);
    v.reports.forEach((r) => { if (r.accepted && r.entropy_bits) pts.push([r.signal, r.entropy_bits[name], true]); });
    const n = Math.max(6, v.reports.length + 1);
    const box = { x: 34 * dpr, y: 8 * dpr, w: canvas.width - 44 * dpr, h: canvas.height - 44 * dpr };
    const { X, Y } = axes(ctx, box, [0, n], [0, Math.ceil(maxBits * 2 + 0.2) / 2],
      { dpr, ystep: maxBits > 3 ? 1 : 0.5, xstep: niceStep(n, 6) < 1 ? 1 : niceStep(n, 6), xlabel: "reward number" });
    // complete uncertainty: log2 of the number of values (dashed, as in Fig. 6)
    ctx.save();
    ctx.setLineDash([5 * dpr, 4 * dpr]);
    ctx.strokeStyle = "#888";
    ctx.lineWidth = 1.3 * dpr;
    ctx.beginPath(); ctx.moveTo(box.x, Y(maxBits)); ctx.lineTo(box.x + box.w, Y(maxBits)); ctx.stroke();
    ctx.restore();
    ctx.fillStyle = "#666";
    // above the dashed line, or below it when the line is at the top of the chart
    const below = Y(maxBits) - box.y < 14 * dpr;
    ctx.textAlign = "right"; ctx.textBaseline = below ? "top" : "bottom";
    ctx.fillText(`max ${maxBits.toFixed(2)} bits`, box.x + box.w - 2 * dpr, Y(maxBits) + (below ? 3 : -2) * dpr);
    // rejected rewards: a grey tick on the axis
    v.reports.forEach((r) => {
      if (r.accepted) return;
      ctx.strokeStyle = "#999"; ctx.lineWidth = 2 * dpr;
      ctx.beginPath(); ctx.moveTo(X(r.signal), Y(0)); ctx.lineTo(X(r.signal), Y(0) - 8 * dpr); ctx.stroke();
    });
    ctx.strokeStyle = "#1d1f23";
    ctx.lineWidth = 2 * dpr;
    ctx.beginPath();
    pts.forEach(([x, y], i) => (i ? ctx.lineTo(X(x), Y(y)) : ctx.moveTo(X(x), Y(y))));
    ctx.stroke();
    pts.forEach(([x, y], i) => {
      ctx.beginPath(); ctx.arc(X(x), Y(y), 3.2 * dpr, 0, 2 * Math.PI);
      ctx.fillStyle = i === 0 && prior ? "#fff" : "#1d1f23";
      ctx.fill(); ctx.strokeStyle = "#1d1f23"; ctx.lineWidth = 1.3 * dpr; ctx.stroke();
    });
  }

  function drawDistances(v) {
    const canvas = $("distances");
    const dpr = fitCanvas(canvas);
    const ctx = canvas.getContext("2d");
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    if (!v) return;
    const ex = v.execution && !v.execution.still ? v.execution : null;
    const series = [{ dist: v.dist, rewards: v.rewards, title: ex ? "teaching" : null }];
    if (ex) series.push({ dist: ex.dist, rewards: [], title: "execution" });
    let ymax = 1000;
    series.forEach((s) => s.dist.forEach((p) => p.d.forEach((d) => { if (d > ymax) ymax = d; })));
    ymax = Math.ceil(ymax / 500) * 500;
    const left = 48 * dpr;
    const gap = 18 * dpr;
    const width = canvas.width - left - 12 * dpr;
    const top = 22 * dpr;
    const h = canvas.height - top - 40 * dpr;
    const widths = ex ? [width * 0.62 - gap / 2, width * 0.38 - gap / 2] : [width];
    let x0 = left;
    series.forEach((s, k) => {
      const tEnd = s.dist.length ? s.dist[s.dist.length - 1].t : 0;
      const tmax = k === 0 ? Math.max(20, tEnd) : Math.max(5, ex.states.length ? ex.states[ex.states.length - 1].t : 5);
      const box = { x: x0, y: top, w: widths[k], h };
      const { X, Y } = axes(ctx, box, [0, tmax], [0, ymax],
        { dpr, ylabels: k === 0, yfmt: (y) => `${y}`, xticks: k === 0 ? 6 : 3, xlabel: "time (s)" });
      s.rewards.forEach((r) => {
        ctx.save();
        ctx.setLineDash([4 * dpr, 4 * dpr]);
        ctx.strokeStyle = r.accepted ? "#8a8f96" : "#c8cbd0";
        ctx.lineWidth = 1 * dpr;
        ctx.beginPath(); ctx.moveTo(X(r.t), box.y); ctx.lineTo(X(r.t), box.y + box.h); ctx.stroke();
        ctx.restore();
      });
      for (let j = 0; j < v.n; j++) {
        ctx.strokeStyle = ballColor(j + 1);
        ctx.lineWidth = 1.8 * dpr;
        ctx.beginPath();
        s.dist.forEach((p, i) => (i ? ctx.lineTo(X(p.t), Y(p.d[j])) : ctx.moveTo(X(p.t), Y(p.d[j]))));
        ctx.stroke();
      }
      if (s.title) {
        ctx.fillStyle = "#1d1f23";
        ctx.font = `600 ${12 * dpr}px system-ui, "DejaVu Sans", sans-serif`;
        ctx.textAlign = "left"; ctx.textBaseline = "bottom";
        ctx.fillText(s.title, box.x + 4 * dpr, top - 4 * dpr);
      }
      x0 += widths[k] + gap;
    });
  }

  // ---- the belief panels and the learned task ---------------------------------------------
  // Whatever task variables the model declares (belief.panels, bayesteach/web/belief.py):
  // bars for a variable with few values, a curve for one with many; each with its entropy.
  const panelsOf = (v) => (v && v.belief ? v.belief.panels : []);
  // the colour of a value from its label: the balls' colours, the robot's, else neutral
  function labelColor(label) {
    const m = /^ball (\d+)$/.exec(label);
    if (m) return ballColor(Number(m[1]));
    return label === "the robot itself" ? ROBOT_COLOR : "#5b6b80";
  }
  const tickText = (panel, x) => panel.tick.replace("{}", String(+x.toFixed(1)));

  function buildPanels(v) {
    const panels = panelsOf(v);
    const key = panels.map((pn) => `${pn.name}:${pn.kind}:${(pn.values || []).length}`).join(",");
    buildLegend(v);
    if (key === panelKey) return;
    panelKey = key;
    const box = $("panels");
    box.replaceChildren();
    panels.forEach((pn) => {
      const card = document.createElement("div");
      card.className = "card";
      card.dataset.testid = `panel-${pn.name}`;
      const h = document.createElement("h3");
      h.textContent = `P(${pn.name})`;
      card.append(h);
      if (pn.kind === "bars") {
        const bars = document.createElement("div");
        bars.className = "bars";
        pn.values.forEach((k, i) => {
          const row = document.createElement("div");
          row.className = "bar-row";
          const label = document.createElement("span");
          label.className = "bar-label";
          label.textContent = pn.labels[i];
          label.style.color = labelColor(pn.labels[i]);
          const track = document.createElement("div");
          track.className = "bar-track";
          const fill = document.createElement("div");
          fill.className = "bar-fill";
          fill.id = `bar-${pn.name}-${k}`;
          fill.style.background = labelColor(pn.labels[i]);
          track.append(fill);
          const value = document.createElement("span");
          value.className = "bar-value";
          value.id = `p-${pn.name}-${k}`;
          value.dataset.testid = `p-${pn.name}-${k}`;
          row.append(label, track, value);
          bars.append(row);
        });
        card.append(bars);
      } else {
        const note = document.createElement("span");
        note.className = "curve-note";
        note.id = `given-${pn.name}`;
        h.append(note);
        const cb = document.createElement("div");
        cb.className = "canvas-box curve-box";
        const c = document.createElement("canvas");
        c.id = `curve-${pn.name}`;
        c.dataset.testid = `curve-${pn.name}`;
        cb.append(c);
        card.append(cb);
      }
      const ent = document.createElement("div");
      ent.className = "card";
      const eh = document.createElement("h3");
      eh.textContent = `Entropy of ${pn.name} per reward`;
      const eb = document.createElement("div");
      eb.className = "canvas-box chart-box";
      const ec = document.createElement("canvas");
      ec.id = `entropy-${pn.name}`;
      eb.append(ec);
      ent.append(eh, eb);
      box.append(card, ent);
    });
  }

  function buildLegend(v) {
    const n = v ? v.n : 0;
    const legend = $("distance-legend");
    legend.replaceChildren(...Array.from({ length: n }, (_, k) => {
      const item = document.createElement("span");
      item.textContent = `ball ${k + 1}`;
      item.style.color = ballColor(k + 1);
      item.style.setProperty("--swatch", ballColor(k + 1));
      return item;
    }));
  }

  // a curve panel: P(value) over the variable's values, its most probable value marked
  function drawCurve(v, pn) {
    const canvas = $(`curve-${pn.name}`);
    if (!canvas) return;
    const dpr = fitCanvas(canvas);
    const ctx = canvas.getContext("2d");
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    const xs = pn.values;
    const ps = pn.probs;
    const pmax = Math.max(...ps, 1e-9);
    const ymax = pmax <= 0.05 ? Math.ceil(pmax * 200) / 200 : Math.ceil(pmax * 20) / 20;
    const unit = pn.tick.replace("{}", "").trim();
    const box = { x: 46 * dpr, y: 8 * dpr, w: canvas.width - 58 * dpr, h: canvas.height - 44 * dpr };
    const { X, Y } = axes(ctx, box, [xs[0], xs[xs.length - 1]], [0, ymax],
      { dpr, ystep: niceStep(ymax, 3), xticks: 6, xlabel: unit ? `${pn.name} (${unit})` : pn.name });
    // complete uncertainty: the uniform level (dashed)
    ctx.save();
    ctx.setLineDash([5 * dpr, 4 * dpr]);
    ctx.strokeStyle = "#888"; ctx.lineWidth = 1.2 * dpr;
    ctx.beginPath(); ctx.moveTo(box.x, Y(1 / xs.length)); ctx.lineTo(box.x + box.w, Y(1 / xs.length)); ctx.stroke();
    ctx.restore();
    ctx.beginPath();
    ctx.moveTo(X(xs[0]), Y(0));
    xs.forEach((x, i) => ctx.lineTo(X(x), Y(ps[i])));
    ctx.lineTo(X(xs[xs.length - 1]), Y(0));
    ctx.closePath();
    ctx.fillStyle = "rgba(31, 78, 140, 0.18)";
    ctx.fill();
    ctx.beginPath();
    xs.forEach((x, i) => (i ? ctx.lineTo(X(x), Y(ps[i])) : ctx.moveTo(X(x), Y(ps[i]))));
    ctx.strokeStyle = "#1f4e8c"; ctx.lineWidth = 2 * dpr;
    ctx.stroke();
    let best = 0;
    ps.forEach((p, i) => { if (p > ps[best]) best = i; });
    // the learned distance (the banner's number) marked on the curve, so the page says one
    // number, not a banner's and a peak's (the browser trial saw 331 against 325 mm)
    const marked = pn.learned !== null && pn.learned !== undefined
      && pn.learned >= xs[0] && pn.learned <= xs[xs.length - 1];
    if (marked) {
      ctx.save();
      ctx.strokeStyle = "#c0392b"; ctx.lineWidth = 1.5 * dpr;
      ctx.beginPath(); ctx.moveTo(X(pn.learned), box.y); ctx.lineTo(X(pn.learned), box.y + box.h);
      ctx.stroke();
      ctx.restore();
    }
    ctx.fillStyle = "#1d1f23";
    ctx.font = `600 ${12 * dpr}px system-ui, "DejaVu Sans", sans-serif`;
    const label = marked ? `learned ${tickText(pn, Math.round(pn.learned))}`
      : `most probable ${tickText(pn, xs[best])}: ${(100 * ps[best]).toFixed(1)} %`;
    const at = marked ? pn.learned : xs[best];
    const width = ctx.measureText(label).width;  // kept inside the plot, next to the mark
    const lx = Math.max(box.x + 2 * dpr, Math.min(X(at) + 6 * dpr, box.x + box.w - width - 2 * dpr));
    ctx.textAlign = "left";
    ctx.textBaseline = "top";
    ctx.fillText(label, lx, box.y + 2 * dpr);
    canvas.dataset.peak = String(ps[best]);
    canvas.dataset.peakValue = String(xs[best]);
    canvas.dataset.learned = marked ? String(pn.learned) : "";
    canvas.dataset.points = String(xs.length);
    const note = $(`given-${pn.name}`);
    if (note) note.textContent = pn.given ? pn.given : "";
  }

  const pct = (p) => `${(100 * p).toFixed(0)} %`;

  // how the model read a press: the likeliest meanings, e.g. "progress 82 %, mistake 10 %"
  function readingText(reading) {
    if (!reading || !reading.length) return "";
    const shown = reading.filter((r, i) => i === 0 || r.p >= 0.05).slice(0, 3);
    return shown.map((r) => `${r.type} ${pct(r.p)}`).join(", ");
  }

  function updateBelief(v) {
    const rep = lastAccepted(v);
    for (const pn of panelsOf(v)) {
      if (pn.kind !== "bars") continue;
      pn.values.forEach((k, i) => {
        const fill = $(`bar-${pn.name}-${k}`);
        const value = $(`p-${pn.name}-${k}`);
        if (!fill || !value) return;
        fill.style.width = `${(100 * pn.probs[i]).toFixed(1)}%`;
        value.textContent = pn.probs[i].toFixed(3);
      });
    }
    // what the robot is doing, how it read the last press, whether it is confident
    const plan = $("plan");
    const planText = v.kind === "live" && v.plan && !v.final ? v.plan.label : "";
    plan.replaceChildren();
    if (planText) {
      const b = document.createElement("b");
      b.textContent = "Doing now: ";
      // done and holding still for a moment: a person sees a robot that stopped and may
      // think it stuck (the browser trial of 2026-12-21); say that a reward is welcome now
      const how = v.plan.showing ? " (showing you what it learned)"
        : v.plan.holding ? " — done, pausing a moment for your reward" : "";
      plan.append(b, planText + how);
    }
    plan.dataset.showing = v.plan && v.plan.showing ? "true" : "false";
    const reading = $("reading");
    const lastReading = v.readings.length ? v.readings[v.readings.length - 1] : null;
    reading.replaceChildren();
    if (lastReading && lastReading.length && !v.final) {
      const b = document.createElement("b");
      b.textContent = `Reward ${v.reports.length} read as: `;
      reading.append(b, readingText(lastReading));
    }
    // the banner: always there (its height reserved, so that nothing below it moves when the
    // robot becomes sure); what the robot thinks you want when it is confident, else its status
    const conf = $("confident");
    const lt = v.learned;
    const guess = lt ? `I think you want: ${lt.describe || lt.text}.` : "";
    const t = v.now ? v.now.t : 0;
    const sureNow = !!(lt && lt.confident && !v.final && v.reports.length > 0);
    // the odds hover about the 20x threshold for a while: keep the banner for
    // BANNER_HOLD_S of session time after the last confident frame, for the same guess,
    // rather than let it flicker on and off from one frame to the next
    // the same guess: the same pair, the separation within 50 mm (it moves a little per frame)
    const same = (h) => !!lt && h.mov === lt.mov && h.wrt === lt.wrt
      && Math.abs((h.d || 0) - (lt.distance_mm || 0)) <= 50;
    if (sureNow) bannerHeld = { mov: lt.mov, wrt: lt.wrt, d: lt.distance_mm, guess, t };
    const sure = sureNow || (!!bannerHeld && same(bannerHeld) && !v.final
                             && t >= bannerHeld.t && t - bannerHeld.t < BANNER_HOLD_S);
    if (!sure) bannerHeld = null;
    const held = sure ? (sureNow ? { wrt: lt.wrt, d: lt.distance_mm } : bannerHeld) : null;
    guessShown = held && held.d ? { wrt: held.wrt, d: held.d } : null;
    conf.dataset.confident = sure ? "true" : "false";
    // the session time of the last confident frame, from which the banner is held
    conf.dataset.sureAt = sure && bannerHeld ? bannerHeld.t.toFixed(2) : "";
    const confirm = v.kind === "live" && v.mode === "teach" ? "Press to confirm." : "Press to confirm (the teacher would).";
    const shown = sure ? { title: sureNow ? guess : bannerHeld.guess, note: confirm }
      : bannerStatus(v);
    setBanner($("confident-text"), shown.title, shown.note);
    // the hidden sizer holds what the banner would say if the robot were sure of its current
    // guess: the box is as tall as the taller of the two, whichever is shown
    setBanner($("confident-sizer"), guess || shown.title, guess ? confirm : shown.note);
    const el = $("learned");
    const result = $("execution-result");
    const ex = v.execution;
    if (v.kind === "replay" && !v.final) {
      el.textContent = `session ${v.replay.id}: replaying…`;
    } else if (!v.learned || (!v.reports.length && !v.final)) {
      el.textContent = "nothing yet: reward the robot when it does something right";
    } else {
      el.textContent = (v.final ? "" : "so far: ") + v.learned.text;
    }
    el.classList.toggle("tentative", !v.final);
    el.dataset.final = v.final ? "true" : "false";
    let text = "";
    if (rep && !v.final && !rep.accepted) text = `reward ${rep.signal} was rejected: ${rep.reason}`;
    if (v.kind === "replay" && v.final) text = `replay of stored session ${v.replay.id} (${v.reports.length} rewards)`;
    if (ex) {
      if (ex.status === "not executable") text = "the robot cannot perform it yet: it has not learned a distance";
      else if (!ex.done) text = "the robot is performing the learned task…";
      else {
        const lt = ex.learned;
        const what = lt.mov === 0 ? "the robot" : `ball ${lt.mov}`;
        text = `done (${ex.status}): ${what} ended ${(ex.separation / 10).toFixed(0)} cm from ball ${lt.wrt}`;
        if (ex.error !== null && ex.error !== undefined && v.task) text += `; ${(ex.error / 10).toFixed(0)} cm from the teacher's target`;
      }
      if (v.sessionId) text += ` · stored as session ${v.sessionId}`;
    }
    result.textContent = text;
    result.dataset.status = ex ? (ex.done ? "done" : "running") : "";
  }

  function setBanner(el, title, note) {
    const t = el.firstElementChild;
    const n = el.lastElementChild;
    if (t.textContent !== title) t.textContent = title;
    if (n.textContent !== note) n.textContent = note;
  }

  // what the banner says while the robot is not sure (the page's status, in words)
  function bannerStatus(v) {
    const who = v.kind === "live" && v.mode === "watch" ? "the teacher wants" : "you want";
    if (v.kind === "replay") {
      return v.final ? { title: `Replay of session ${v.replay.id} finished.`, note: "“Back to teaching” returns to the live room." }
        : { title: `Replaying session ${v.replay.id}…`, note: "The rewards appear as they were given." };
    }
    if (v.execution) {
      return v.execution.done ? { title: "Teaching is over.", note: "The robot has performed what it learned." }
        : { title: "Teaching is over.", note: "The robot is performing what it learned…" };
    }
    if (v.final || finishing) return { title: "Teaching is over.", note: "The robot is about to perform what it learned." };
    if (!v.reports.length) {
      return { title: `Not sure yet what ${who}.`,
        note: v.mode === "watch" ? "The simulated teacher rewards the robot." : "Reward the robot whenever it does something right." };
    }
    return { title: `Not sure yet what ${who}.`,
      note: `${v.reports.length} reward${v.reports.length === 1 ? "" : "s"} so far; the robot says here when it is sure.` };
  }

  // ---- animation ----------------------------------------------------------------------------
  function stepExecution(v, wallDt) {
    const ex = v.execution;
    if (!ex || ex.done || !ex.states.length) return;
    ex.t += wallDt * speed;
    const lastT = ex.states[ex.states.length - 1].t;
    const s = stateAt(ex.states, Math.min(ex.t, lastT));
    ex.current = s;
    const tr = ex.trail;
    const l = tr[tr.length - 1];
    if (!l || Math.hypot(s.robot[0] - l[0], s.robot[1] - l[1]) > 6) tr.push([s.robot[0], s.robot[1]]);
    if (s.t - ex.lastDistT >= 0.1) {
      ex.dist.push({ t: s.t, d: s.balls.map((b) => Math.hypot(b[0] - s.robot[0], b[1] - s.robot[1])) });
      ex.lastDistT = s.t;
      chartsDirty = true;
    }
    if (ex.t >= lastT) { ex.done = true; chartsDirty = true; updateControls(); }
    const canvas = $("room");
    canvas.dataset.robotX = s.robot[0].toFixed(1);
    canvas.dataset.robotY = s.robot[1].toFixed(1);
  }

  function animate(nowMs) {
    const wallDt = Math.min((nowMs - lastAnim) / 1000, 0.25);
    lastAnim = nowMs;
    if (view && view.kind === "replay") stepReplay(view, wallDt);
    if (live) stepExecution(live, wallDt);
    if (view) {
      drawRoom(view);
      const shown = view.execution && view.execution.current ? view.execution.current : view.now;
      $("time").textContent = shown.t.toFixed(1);
      // the execution has its own clock, from the start layout: say so
      $("time-label").textContent = shown === view.now ? "t" : "execution t";
      if (!(view.execution && view.execution.current)) {
        $("room").dataset.robotX = shown.robot[0].toFixed(1);
        $("room").dataset.robotY = shown.robot[1].toFixed(1);
      }
      if (chartsDirty && nowMs - lastChartDraw > 90) {
        chartsDirty = false;
        lastChartDraw = nowMs;
        for (const pn of panelsOf(view)) {
          drawEntropy(`entropy-${pn.name}`, view, pn);
          if (pn.kind === "curve") drawCurve(view, pn);
        }
        drawDistances(view);
        updateBelief(view);
        updateControls();
      }
    }
    requestAnimationFrame(animate);
  }

  window.addEventListener("resize", () => { chartsDirty = true; });
  bind();
  connect();
  refreshSessions();
  requestAnimationFrame(animate);
})();
