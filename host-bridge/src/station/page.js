// The station page: a view of the cab. Everything shown, the instructor controls included,
// comes from the cab's state stream (its frames on the bus), never from a click: a click
// sends a command, and the control changes when the cab's state says so. Drawn each display
// frame from the last states (interpolated). Plain Canvas, no libraries (offline machines).
// Addresses are relative, so the station can be served under a prefix.
"use strict";
(function () {
  const $ = (id) => document.getElementById(id);
  // Measured here, read by the browser test: display frame intervals, and the latency from a
  // lever key's event to the display frame that first shows the cab's lever echo moved.
  // Its parts: `inputs` from the key event to its handler (the browser's input path),
  // `arrivals` to the arrival of that state, before it is displayed.
  const perf = (window.stationPerf = { frames: 0, intervals: [], latencies: [], inputs: [], arrivals: [], states: 0 });

  let cfg = { cab: "?", levers: false, token_needed: false, runs: false, faults: [], assists: [] };
  // A stored session played back (`replay?session=N`): its own stream, no command path.
  const replaySession = /\/replay$/.test(location.pathname) ? new URLSearchParams(location.search).get("session") : null;
  let run = { title: "", choice: null, bay: null };
  let me = null; // this page's client number
  let holder = { holder: "free" };
  let authed = false;
  const states = []; // recent states, oldest first
  let offset = null; // local clock − sim time [s], smallest seen
  let last = null;
  let lastArrival = 0;
  const hist = []; // one state per 50 ms over the last minute, for the plots
  let ws = null;
  let nextId = 1;
  const waiting = new Map(); // command id → callback of its reply

  // --- the token: asked for, kept for this tab only, never in the address ---
  const token = () => sessionStorage.getItem("station-token");
  function askToken(why) {
    $("token-form").hidden = false;
    $("token-msg").textContent = why || "";
    $("token").focus();
  }
  $("token-form").onsubmit = (e) => {
    e.preventDefault();
    sessionStorage.setItem("station-token", $("token").value.trim());
    $("token").value = "";
    authenticate();
  };
  function authenticate() {
    if (!cfg.token_needed || authed) return;
    const t = token();
    if (!t) { askToken(); return; }
    send({ auth: t }).then((r) => {
      if (r.ok) { authed = true; $("token-form").hidden = true; say(""); }
      else { sessionStorage.removeItem("station-token"); askToken(r.error); }
    });
  }

  function title() { $("cab").textContent = "cab " + cfg.cab + (run.title ? " · " + run.title : ""); }

  function connect() {
    const url = replaySession ? new URL("ws/replay?session=" + encodeURIComponent(replaySession), location.href) : new URL("ws", location.href);
    url.protocol = location.protocol === "https:" ? "wss:" : "ws:";
    ws = new WebSocket(url);
    ws.onopen = () => { set("link", "textContent", "live"); };
    ws.onclose = () => {
      if (replaySession) { stale("replay stream closed: reload the page to play it again"); return; }
      stale("lost, reconnecting");
      waiting.forEach((f) => f({ ok: false, error: "the stream was lost" }));
      waiting.clear();
      authed = false; me = null;
      setTimeout(connect, 1000);
    };
    ws.onmessage = (ev) => {
      let m;
      try { m = JSON.parse(ev.data); } catch (e) { return; }
      if (m.type === "state") onState(m);
      else if (m.type === "score") addScore(m);
      else if (m.type === "scores") { clearScores(); m.scores.forEach(addScore); }
      else if (m.type === "run") newRun(m);
      else if (m.type === "bay") { run.bay = m.bay; }
      else if (m.type === "driver") { holder = m; showDriver(); }
      else if (m.type === "timeline") showTimeline(m);
      else if (m.type === "session") showSession(m);
      else if (m.type === "hello") { me = m.client; authed = m.authed || !m.token_needed; showDriver(); authenticate(); }
      else if (m.type === "reply") {
        const f = waiting.get(m.id);
        if (f) { waiting.delete(m.id); f(m); } else if (!m.ok) { say(m.error); if (replaySession) $("r-msg").textContent = m.error; }
      }
    };
  }

  // A command over the WebSocket; its reply, in order.
  function send(cmd) {
    return new Promise((resolve) => {
      if (!ws || ws.readyState !== 1) { resolve({ ok: false, error: "not connected" }); return; }
      const id = nextId++;
      waiting.set(id, resolve);
      ws.send(JSON.stringify(Object.assign({ id }, cmd)));
    });
  }
  function command(cmd) {
    if (replaySession) { say("a replay sends no command: nothing reaches a cab"); return Promise.resolve({ ok: false }); }
    say("");
    return send(cmd).then((r) => {
      if (!r.ok) { say(r.error); if (/token/.test(r.error || "") && cfg.token_needed) { authed = false; askToken(r.error); } }
      else if (r.result) say(r.result);
      return r;
    });
  }

  function stale(why) {
    document.body.classList.add("stale");
    set("link", "textContent", why);
    set("mode", "textContent", "–");
  }

  function onState(s) {
    perf.states++;
    const now = performance.now() / 1000;
    lastArrival = performance.now();
    document.body.classList.remove("stale");
    set("link", "textContent", "live");
    // Time going back is a new run (or a restarted cab): the old states are not its past.
    if (last && s.t < last.t - 0.5) { states.length = 0; offset = null; hist.length = 0; }
    const off = now - s.t;
    if (offset === null || off < offset || off - offset > 1.0) offset = off;
    states.push(s);
    while (states.length > 50) states.shift();
    if (!hist.length || s.t - hist[hist.length - 1].t >= 0.05 || s.t < hist[hist.length - 1].t) hist.push(s);
    while (hist.length && (hist[hist.length - 1].t - hist[0].t > 60 || hist[0].t > s.t)) hist.shift();
    if (pending && pending.arrived === undefined && moved(pending, s)) {
      pending.arrived = performance.now();
      perf.arrivals.push(pending.arrived - pending.t0);
    }
    last = s;
    controls(s);
  }

  // The lever echo of `s` has moved the way the pending key did.
  function moved(p, s) {
    const v = s["lever_" + p.axis];
    return (p.sign > 0 && v > p.from + 0.02) || (p.sign < 0 && v < p.from - 0.02);
  }

  // Another run started: its states start from t = 0, its scores from none, its controls
  // from what its cab reports.
  function newRun(m) {
    run = m;
    title();
    if (replaySession && m.verdict) {
      const v = m.verdict;
      $("r-verdict").textContent = v.pass === true ? "session: PASS" : v.pass === false ? "session: FAIL (" + v.failed.join(", ") + ")" : "";
      $("r-verdict").className = v.pass === false ? "bad" : "ok";
    }
    states.length = 0; hist.length = 0; offset = null; last = null; pending = null;
    clearScores();
    for (const k of Object.keys(dirty)) delete dirty[k];
    if (m.choice !== null && m.choice !== undefined) { runChoice = JSON.stringify(m.choice); selectRun(); }
    stale("new run: waiting for its first state");
  }

  // Only what changed is written: the display frame's main-thread work stays small, so
  // input and stream messages wait less for it.
  const shown = {};
  function set(id, prop, v) {
    const k = id + "." + prop;
    if (shown[k] === v) return;
    shown[k] = v; $(id)[prop] = v;
  }
  const lamp = (on, name, warn) => (on ? "[" + name + (warn ? "!" : "") + "]" : "");

  function status(s) {
    set("mode", "textContent", s.mode_name);
    set("s-mode", "textContent", s.mode_name);
    set("s-mode", "className", s.mode_name === "Ready" || s.mode_name === "Running" ? "ok" : "bad");
    set("frozen", "textContent", s.frozen ? "FROZEN" : "");
    set("time", "textContent", s.t.toFixed(1));
    set("trolley", "textContent", s.trolley_x.toFixed(2));
    set("rope", "textContent", s.hoist_l.toFixed(2));
    set("swing", "textContent", Math.hypot(s.phi, s.theta).toFixed(3));
    set("faults", "textContent", s.fault_names.length ? s.fault_names.join(", ") : "none");
    set("faults", "className", s.fault_names.length ? "bad" : "ok");
    set("alarms", "textContent", s.alarm_names.length ? s.alarm_names.join(", ") : "none");
    set("alarms", "className", s.alarm_names.length ? "bad" : "ok");
    const sp = s.spreader;
    set("spreader", "textContent", sp ? [lamp(sp.landed, "landed"), lamp(sp.aligned, "aligned"), lamp(sp.locked, "locked"),
      lamp(sp.collision, "COLLISION", true)].filter((x) => x).join(" ") || "airborne" : "–");
    const i = s.inputs;
    set("inputs", "textContent", i ? (i.estop_open ? "e-stop OPEN" : "closed") + " / key " + (i.key ? "on" : "off") : "–");
    set("inputs", "className", i && (i.estop_open || !i.key) ? "bad" : "ok");
    set("host", "textContent", s.host_ok ? "ok" : "LOST");
    set("host", "className", s.host_ok ? "ok" : "bad");
    set("cpu", "textContent", s.cpu_load + " %");
    set("buserr", "textContent", String(s.bus_errors));
    set("levers", "textContent", [s.lever_hoist, s.lever_trolley, s.lever_gantry].map((v) => v.toFixed(2)).join(" / "));
    const w = s.wbv;
    set("wbv", "textContent", w.rms.toFixed(3) + " m/s² / " + w.vdv.toFixed(3) + " / " + w.a8.toFixed(3) + " m/s²");
  }

  // The instructor controls as the cab's state has them. A field being edited keeps what is
  // typed until it is sent; the bus's value is shown beside it meanwhile.
  const dirty = {};
  function field(id, v) {
    const el = $(id);
    if (dirty[id] || document.activeElement === el || el.value === v) return;
    el.value = v;
  }
  function controls(s) {
    set("freeze", "className", s.frozen ? "on" : "");
    set("freeze", "ariaPressed", s.frozen ? "true" : "false");
    const c = s.instructor;
    const inj = c ? c.inject : [];
    for (const n of cfg.faults) set("inject-" + n, "className", inj.includes(n) ? "on" : "");
    for (const n of cfg.assists) {
      const box = $("a-" + n), on = s.assists.includes(n);
      if (box.checked !== on) box.checked = on;
    }
    if (c) {
      field("w-mean", c.wind_mean.toFixed(1));
      field("w-dir", c.wind_dir_deg.toFixed(0));
      field("w-gust", c.gust.toFixed(2));
      field("scn", String(c.scenario));
      set("wind-now", "textContent", "on the bus: " + c.wind_mean.toFixed(1) + " m/s towards " + c.wind_dir_deg.toFixed(0) +
        "°, gusts " + c.gust.toFixed(2));
      set("scn-now", "textContent", "on the bus: " + c.scenario);
    } else {
      field("w-mean", "0"); field("w-dir", "0"); field("w-gust", "0"); field("scn", "0");
      set("wind-now", "textContent", "on the bus: no instructor command yet (calm)");
      set("scn-now", "textContent", "");
    }
  }
  for (const id of ["w-mean", "w-dir", "w-gust", "scn"]) $(id).addEventListener("input", () => { dirty[id] = true; });

  function clearScores() { while ($("scores").rows.length > 1) $("scores").deleteRow(-1); }
  function addScore(m) {
    const r = $("scores").insertRow(-1);
    [m.n, m.mv, m.cycle_time.toFixed(1), m.max_swing.toFixed(3), m.residual_swing.toFixed(4),
      m.landing_speed.toFixed(2) + (m.hard_landing ? " HARD" : ""), (m.align_error * 1000).toFixed(1), m.attempts, m.collisions,
      m.pass === true ? "yes" : m.pass === false ? "no: " + m.failed.join(", ") : "–"]
      .forEach((v) => { r.insertCell(-1).textContent = v; });
    if (m.pass === false) r.className = "bad";
  }

  // The state at display time, linear between the two around it (the stream arrives at
  // 100 Hz, the display runs at its own rate). Display time is one state period behind the
  // earliest a state can arrive (offset), so the newest state is shown as soon as it is here
  // and the motion between two states is still interpolated; other fields are the newer one's.
  const KEYS = ["trolley_x", "gantry_y", "hoist_l", "phi", "theta", "payload_x", "payload_y", "payload_z", "cyl_pos"];
  const BEHIND = 0.01;
  function at(now) {
    if (!states.length) return null;
    const t = now - offset - BEHIND;
    let i = states.length - 1;
    while (i > 0 && states[i - 1].t > t) i--;
    const b = states[i], a = states[i - 1];
    if (!a || b.t <= a.t || t >= b.t) return b;
    const f = Math.max(0, Math.min(1, (t - a.t) / (b.t - a.t)));
    const o = Object.assign({}, b);
    for (const k of KEYS) o[k] = a[k] + f * (b[k] - a[k]);
    return o;
  }

  // --- drawing: canvases at the screen's pixel density, drawn in CSS pixels ---
  const canvases = {};
  function canvas(id) {
    const el = $(id);
    const c = { el, ctx: el.getContext("2d"), w: 0, h: 0, dpr: 0 };
    canvases[id] = c;
    return c;
  }
  function fit(c) {
    const dpr = window.devicePixelRatio || 1, w = c.el.clientWidth, h = c.el.clientHeight;
    if (w !== c.w || h !== c.h || dpr !== c.dpr) {
      c.w = w; c.h = h; c.dpr = dpr;
      c.el.width = Math.round(w * dpr); c.el.height = Math.round(h * dpr);
      c.dirty = true;
    }
    c.ctx.setTransform(c.dpr, 0, 0, c.dpr, 0, 0);
    return c;
  }
  const sideC = canvas("side"), planC = canvas("plan"), plotsC = canvas("plots");
  const PALETTE = ["#2d6b3c", "#b8872a", "#335a8a", "#8a3a3a", "#5a3a8a", "#3a7a7a"];
  const geo = () => (run.bay && run.bay.geometry) || { suspension_height: 34, spreader_height: 0.6, container: [2.438, 12.192, 2.591], trolley_x: [-12, 62], gantry_y: [0, 300] };

  // The top of what lies under (x, y) among `sup` below `below`, or the view's floor.
  function under(sup, x0, x1, y0, y1, below, floor) {
    let top = floor;
    for (const o of sup) if (o.top < below - 1e-3 && o.x[0] < x1 && o.x[1] > x0 && o.y[0] < y1 && o.y[1] > y0) top = Math.max(top, o.top);
    return top;
  }

  function drawSide(s) {
    const c = fit(sideC).ctx, W = sideC.w, H = sideC.h, g = geo();
    const X0 = g.trolley_x[0] - 10, X1 = g.trolley_x[1] + 8, ZMIN = -4, Z1 = g.suspension_height + 14;
    const k = Math.min(W / (X1 - X0), (H - 10) / (Z1 - ZMIN));
    const sx = (x) => (x - X0) * k, sz = (z) => H - 6 - (z - ZMIN) * k;
    c.clearRect(0, 0, W, H);
    c.font = "11px sans-serif";
    const sup = run.bay ? run.bay.supports : [];
    const [cw, cl, ch] = g.container;
    const y0 = s.gantry_y - cl / 2, y1 = s.gantry_y + cl / 2;
    // Supports, lowest first: those in the spreader's row solid, the rest faint. What is
    // drawn where is kept for the browser test (in CSS pixels, with the scale).
    const drawn = [];
    [...sup].sort((a, b) => a.top - b.top).forEach((o, i) => {
      const bottom = under(sup, o.x[0], o.x[1], o.y[0], o.y[1], o.top, ZMIN);
      c.globalAlpha = o.y[0] < y1 && o.y[1] > y0 ? 1 : 0.3;
      c.fillStyle = o.container ? PALETTE[i % PALETTE.length] : o.top <= 0.01 ? "#777" : "#555";
      const r = { x: sx(o.x[0]), y: sz(o.top), w: sx(o.x[1]) - sx(o.x[0]), h: sz(bottom) - sz(o.top), container: o.container, colour: c.fillStyle, alpha: c.globalAlpha };
      drawn.push(r);
      c.fillRect(r.x, r.y, r.w, r.h);
      if (o.container) { c.strokeStyle = "#111"; c.lineWidth = 1; c.strokeRect(sx(o.x[0]), sz(o.top), sx(o.x[1]) - sx(o.x[0]), sz(bottom) - sz(o.top)); }
    });
    c.globalAlpha = 1;
    perf.scene = { supports: drawn, k, X0, ZMIN, H, carried: false };
    if (!run.bay) { c.fillStyle = "#123"; c.fillText("the bay is not known on the bus (the cab runs its own program)", 8, H - 12); }
    else if (!sup.length) { c.fillStyle = "#123"; c.fillText("no bay in this run: nothing to land on", 8, H - 12); }
    // Targets: the active one marked, the done ones faint.
    const active = s.spreader ? s.spreader.target : null;
    (run.bay ? run.bay.targets : []).forEach((t, i) => {
      const top = under(sup, t[0] - 0.01, t[0] + 0.01, t[1] - 0.01, t[1] + 0.01, 1e9, 0);
      const done = active === null || i < active;
      c.fillStyle = i === active ? "#ffe000" : done ? "rgba(0,0,0,0.25)" : "#fff";
      c.beginPath(); c.moveTo(sx(t[0]), sz(top) - 2); c.lineTo(sx(t[0]) - 6, sz(top) - 12); c.lineTo(sx(t[0]) + 6, sz(top) - 12); c.fill();
      c.fillStyle = "#111"; c.fillText(String(i + 1), sx(t[0]) - 3, sz(top) - 14);
    });
    // The crane: portal and boom at the suspension height, the trolley, rope and spreader.
    const top = g.suspension_height;
    c.fillStyle = "rgba(201,162,39,0.45)";
    c.fillRect(sx(-12), sz(top + 6), sx(-10.8) - sx(-12), sz(ZMIN) - sz(top + 6));
    c.fillRect(sx(16), sz(top + 6), sx(17.2) - sx(16), sz(ZMIN) - sz(top + 6));
    c.fillStyle = "#c9a227";
    c.fillRect(sx(g.trolley_x[0] - 2), sz(top + 1.2), sx(g.trolley_x[1] + 2) - sx(g.trolley_x[0] - 2), sz(top) - sz(top + 1.2));
    const tx = s.trolley_x;
    c.fillStyle = "#333"; c.fillRect(sx(tx - 2), sz(top + 1.8), sx(tx + 2) - sx(tx - 2), sz(top + 1.2) - sz(top + 1.8));
    const px = s.payload_x, pz = s.payload_z, plane = pz - g.spreader_height;
    c.strokeStyle = "#111"; c.lineWidth = 1; c.beginPath(); c.moveTo(sx(tx), sz(top)); c.lineTo(sx(px), sz(pz)); c.stroke();
    const sp = s.spreader || {};
    const carried = sp.locked || (s.spreader === null && run.bay && run.bay.loaded);
    perf.scene.carried = !!carried;
    if (carried) {
      c.fillStyle = "#c23b22"; c.fillRect(sx(px - cw / 2), sz(plane), sx(px + cw / 2) - sx(px - cw / 2), sz(plane - ch) - sz(plane));
      c.strokeStyle = "#111"; c.strokeRect(sx(px - cw / 2), sz(plane), sx(px + cw / 2) - sx(px - cw / 2), sz(plane - ch) - sz(plane));
    }
    c.fillStyle = sp.collision ? "#ff2020" : sp.aligned ? "#30d050" : "#f2c200";
    c.fillRect(sx(px - cw / 2 - 0.3), sz(pz), sx(px + cw / 2 + 0.3) - sx(px - cw / 2 - 0.3), sz(plane) - sz(pz));
    // Twistlock lamps.
    const lamps = [["landed", sp.landed, "#30d050"], ["aligned", sp.aligned, "#30d050"], ["locked", sp.locked, "#f29a00"], ["collision", sp.collision, "#ff2020"]];
    lamps.forEach(([n, on, col], i) => {
      c.fillStyle = on ? col : "rgba(0,0,0,0.25)";
      c.beginPath(); c.arc(14 + i * 74, 14, 6, 0, 7); c.fill();
      c.fillStyle = "#123"; c.fillText(n, 24 + i * 74, 18);
    });
    // Seat stroke bar.
    c.fillStyle = "#222"; c.fillRect(W - 26, 20, 10, 100);
    c.fillStyle = "#f2c200"; c.fillRect(W - 26, 70 - s.cyl_pos * 1000, 10, 3);
    c.fillStyle = "#111"; c.fillText("seat", W - 36, 134);
  }

  function drawPlan(s) {
    const c = fit(planC).ctx, W = planC.w, H = planC.h, g = geo();
    const X0 = g.trolley_x[0] - 10, X1 = g.trolley_x[1] + 8, k = W / (X1 - X0);
    const sx = (x) => (x - X0) * k;
    const yc = s.gantry_y, sy = (y) => H / 2 - (y - yc) * k;
    c.clearRect(0, 0, W, H);
    const sup = run.bay ? run.bay.supports : [];
    [...sup].sort((a, b) => a.top - b.top).forEach((o, i) => {
      c.fillStyle = o.container ? PALETTE[i % PALETTE.length] : o.top <= 0.01 ? "#777" : "#555";
      c.fillRect(sx(o.x[0]), sy(o.y[1]), sx(o.x[1]) - sx(o.x[0]), sy(o.y[0]) - sy(o.y[1]));
    });
    const active = s.spreader ? s.spreader.target : null;
    (run.bay ? run.bay.targets : []).forEach((t, i) => {
      c.strokeStyle = i === active ? "#ffe000" : "rgba(255,255,255,0.5)"; c.lineWidth = 2;
      c.beginPath(); c.moveTo(sx(t[0]) - 5, sy(t[1])); c.lineTo(sx(t[0]) + 5, sy(t[1])); c.moveTo(sx(t[0]), sy(t[1]) - 5); c.lineTo(sx(t[0]), sy(t[1]) + 5); c.stroke();
    });
    c.fillStyle = "#c9a227"; c.fillRect(sx(g.trolley_x[0] - 2), sy(yc + 1.5), sx(g.trolley_x[1] + 2) - sx(g.trolley_x[0] - 2), sy(yc - 1.5) - sy(yc + 1.5));
    c.fillStyle = "#ddd"; c.fillRect(sx(s.trolley_x - 1.5), sy(yc + 2), 3 * k, 4 * k);
    const [cw, cl] = g.container, sp = s.spreader || {};
    c.fillStyle = sp.locked ? "#c23b22" : sp.collision ? "#ff2020" : sp.aligned ? "#30d050" : "#f2c200";
    c.fillRect(sx(s.payload_x - cw / 2), sy(s.payload_y + cl / 2), cw * k, cl * k);
    c.fillStyle = "#111"; c.font = "11px sans-serif"; c.fillText("plan  y " + s.gantry_y.toFixed(1) + " m", 4, 12);
  }

  function drawPlots() {
    const c = fit(plotsC).ctx, W = plotsC.w, H = plotsC.h;
    c.clearRect(0, 0, W, H);
    const panels = [
      ["swing φ θ [rad]", [["phi", "#ff6b5e"], ["theta", "#6bb2ff"]]],
      ["tension [kN]", [["tension", "#7ddc7d", 1e-3]]],
      ["cylinder [mm]", [["cyl_pos", "#ffb35e", 1e3]]],
      ["cue acc [m/s²]", [["cue_acc", "#c89bff"]]],
    ];
    const ph = H / panels.length;
    if (!hist.length) return;
    const t1 = hist[hist.length - 1].t, t0 = t1 - 60;
    panels.forEach(([name, series], k) => {
      let lo = Infinity, hi = -Infinity;
      for (const s of hist) for (const [key, , sc] of series) { const v = s[key] * (sc || 1); lo = Math.min(lo, v); hi = Math.max(hi, v); }
      if (hi - lo < 1e-6) { lo -= 0.5; hi += 0.5; }
      const y = (v) => k * ph + ph - 4 - (v - lo) / (hi - lo) * (ph - 16);
      c.strokeStyle = "#333"; c.lineWidth = 1; c.strokeRect(0.5, k * ph + 0.5, W - 1, ph - 1);
      for (const [key, col, sc] of series) {
        c.strokeStyle = col; c.beginPath();
        hist.forEach((s, i) => { const x = (s.t - t0) / 60 * W, v = y(s[key] * (sc || 1)); if (i) c.lineTo(x, v); else c.moveTo(x, v); });
        c.stroke();
      }
      c.fillStyle = "#9ab"; c.font = "10px sans-serif";
      c.fillText(name + "  " + lo.toFixed(3) + " … " + hi.toFixed(3), 4, k * ph + 11);
    });
  }

  let prevFrame = null, plotted;
  function frame(ts) {
    if (prevFrame !== null) {
      perf.intervals.push(ts - prevFrame);
      if (perf.intervals.length > 600) perf.intervals.shift();
    }
    prevFrame = ts;
    perf.frames++;
    if (ws && ws.readyState === 1 && last && performance.now() - lastArrival > 1000) stale("no state for " + ((performance.now() - lastArrival) / 1000).toFixed(0) + " s");
    const s = at(ts / 1000);
    if (s) {
      status(s);
      if (pending && moved(pending, s)) {
        perf.latencies.push(performance.now() - pending.t0);
        pending = null;
      }
      drawSide(s);
      drawPlan(s);
    }
    // The plots change with the history (a point per 50 ms), not with every frame.
    const h = hist.length ? hist[hist.length - 1] : null;
    if (h !== plotted || plotsC.dirty) { plotted = h; plotsC.dirty = false; drawPlots(); }
    pollPad();
    requestAnimationFrame(frame);
  }

  // --- instructor commands: each control changes when the cab's state does ---
  function say(t) { $("msg").textContent = t || ""; }
  $("freeze").onclick = () => command({ freeze: !(last && last.frozen) });
  $("reset").onclick = () => command({ reset: true });
  $("clear").onclick = () => {
    $("clear").disabled = true;
    say("clearing: injections released, waiting for the cab's inputs, then reset …");
    command({ clear: true }).then(() => { $("clear").disabled = false; });
  };
  $("wind").onclick = () => {
    command({ wind: { mean: +$("w-mean").value, dir_deg: +$("w-dir").value, gust: +$("w-gust").value } })
      .then((r) => { if (r.ok) for (const id of ["w-mean", "w-dir", "w-gust"]) delete dirty[id]; });
  };
  $("set-scn").onclick = () => command({ scenario: +$("scn").value }).then((r) => { if (r.ok) delete dirty.scn; });
  // The assists as a set: the cab's set with this box changed.
  for (const box of $("assists").querySelectorAll("input")) {
    box.onchange = () => {
      const on = new Set(last ? last.assists : []);
      if (box.checked) on.add(box.value); else on.delete(box.value);
      box.checked = !box.checked; // shown as the cab has it until the cab says otherwise
      command({ assists: [...on] });
    };
  }
  // The runs on offer (sitl serve): each option's value is the command's `run`.
  let runChoice = null;
  function selectRun() { if (runChoice !== null && document.activeElement !== $("run")) $("run").value = runChoice; }
  function listRuns() {
    fetch("api/runs").then((r) => r.json()).then((l) => {
      if (!l.choosable) return;
      const sel = $("run");
      sel.textContent = "";
      const add = (group, label, value) => {
        const o = document.createElement("option");
        o.textContent = label; o.value = JSON.stringify(value); group.appendChild(o);
      };
      add(sel, "default bay", "default");
      for (const [kind, names] of [["scenario", l.scenarios], ["drill", l.drills]]) {
        if (!names.length) continue;
        const g = document.createElement("optgroup"); g.label = kind + "s";
        names.forEach((n) => add(g, n, { [kind]: n }));
        sel.appendChild(g);
      }
      selectRun();
      $("run-choice").hidden = false;
    }).catch((e) => say(String(e)));
  }
  $("start-run").onclick = () => command({ run: JSON.parse($("run").value) });

  // --- who drives ---
  const iDrive = () => holder.holder === "page" && holder.client === me;
  function showDriver() {
    let text;
    if (!cfg.levers) text = "The levers are the cab's own here.";
    else if (iDrive()) text = "This page drives the levers (click the scene, then the keys).";
    else if (holder.holder === "page") text = "View only: page " + holder.client + " drives the levers.";
    else if (holder.holder === "scenario") text = "View only: the scenario's lever series drives the levers until " + holder.until.toFixed(1) + " s.";
    else text = "Nobody drives the levers.";
    set("driver", "textContent", text);
    $("take").hidden = !cfg.levers || iDrive() || holder.holder === "scenario";
    $("take").textContent = holder.holder === "page" ? "take the levers over" : "take the levers";
    $("release").hidden = !iDrive();
    set("scene-hint", "textContent", iDrive() && document.activeElement !== $("scene") ? "click here to drive" : "");
    if (!iDrive()) { held.clear(); sent = null; }
  }
  $("take").onclick = () => command({ drive: "take" });
  $("release").onclick = () => { held.clear(); command({ drive: "release" }); };

  // --- trainee levers: only from the page that drives, only while the scene has focus ---
  const held = new Set();
  let pad = { hoist: 0, trolley: 0, gantry: 0, lock: false, unlock: false };
  let sent = null, lastSend = 0, pending = null;
  function levers() {
    const g = held.has("Shift") ? 1 : 0.5;
    const k = (a, b) => (held.has(a) ? g : 0) - (held.has(b) ? g : 0);
    return {
      hoist: k("w", "s") || pad.hoist,
      trolley: k("ArrowRight", "ArrowLeft") || pad.trolley,
      gantry: k("ArrowUp", "ArrowDown") || pad.gantry,
      lock: held.has("l") || pad.lock,
      unlock: held.has("u") || pad.unlock,
    };
  }
  // `since`: when the input that changed the levers happened (an event's timeStamp).
  function sendLevers(force, since) {
    if (replaySession) return;
    if (!cfg.levers || !iDrive() || !authed || !ws || ws.readyState !== 1) return;
    const l = levers();
    const js = JSON.stringify({ levers: l });
    const now = performance.now();
    const active = l.hoist || l.trolley || l.gantry || l.lock || l.unlock;
    if (js === sent && !(force && active && now - lastSend > 200)) return;
    if (sent !== null && last) {
      const prev = JSON.parse(sent).levers;
      if (since !== undefined) perf.inputs.push(now - since);
      for (const axis of ["hoist", "trolley", "gantry"]) {
        if (l[axis] !== prev[axis]) pending = { axis, sign: Math.sign(l[axis] - prev[axis]), from: last["lever_" + axis], t0: since === undefined ? now : since };
      }
    }
    // Lever samples are not answered unless refused.
    ws.send(js); sent = js; lastSend = now;
  }
  const scene = $("scene");
  const norm = (e) => (e.key.length === 1 ? e.key.toLowerCase() : e.key);
  const LEVER_KEYS = ["ArrowLeft", "ArrowRight", "ArrowUp", "ArrowDown", "w", "s", "l", "u", "Shift"];
  scene.addEventListener("keydown", (e) => {
    const k = norm(e);
    if (k === " ") { held.clear(); e.preventDefault(); }
    else if (LEVER_KEYS.includes(k)) { held.add(k); e.preventDefault(); }
    else return;
    sendLevers(false, e.timeStamp);
  });
  scene.addEventListener("keyup", (e) => { if (held.delete(norm(e))) sendLevers(false, e.timeStamp); });
  scene.addEventListener("mousedown", () => scene.focus());
  scene.addEventListener("focus", showDriver);
  // Focus elsewhere (a button, another window): every lever to zero.
  scene.addEventListener("blur", () => { held.clear(); sendLevers(false); showDriver(); });
  addEventListener("blur", () => { held.clear(); sendLevers(false); });
  setInterval(() => sendLevers(true), 100);

  function pollPad() {
    const gp = navigator.getGamepads ? [...navigator.getGamepads()].find((g) => g) : null;
    if (!gp) return;
    const dz = (v) => (Math.abs(v) < 0.08 ? 0 : Math.max(-1, Math.min(1, v)));
    pad = { trolley: dz(gp.axes[0] || 0), hoist: -dz(gp.axes[1] || 0), gantry: dz(gp.axes[2] || 0),
      lock: !!(gp.buttons[0] && gp.buttons[0].pressed), unlock: !!(gp.buttons[1] && gp.buttons[1].pressed) };
    set("pad", "textContent", "gamepad: " + gp.id);
    sendLevers(false);
  }

  // --- the trainee signed in at the cab, and the records ---
  function post(path, body) {
    const headers = { "Content-Type": "application/json" };
    if (cfg.token_needed && token()) headers.Authorization = "Bearer " + token();
    return fetch(path, { method: "POST", headers, body: JSON.stringify(body) })
      .then((r) => (r.ok ? r.json().then((m) => { showSession(m); say(""); }) : r.text().then((t) => say(t))))
      .catch((e) => say(String(e)));
  }
  $("signin").onsubmit = (e) => { e.preventDefault(); post("api/session", { trainee: $("trainee").value }); };
  $("end-session").onclick = () => post("api/session", { end: true });
  let sessionSeq = 0;
  function showSession(m) {
    // The newest wins: a reply to a sign-in can come after the push that it is recording.
    if (m.seq < sessionSeq) return;
    sessionSeq = m.seq;
    const r = m.records || {};
    let t;
    if (!r.on) t = "records off: " + (r.off || "none here");
    else if (m.trainee) {
      const rec = m.recording || {};
      t = "signed in: " + m.trainee + (rec.trainee ? " (recording" + (rec.dropped ? ", " + rec.dropped + " records dropped" : "") + ")" : " (starting)") + " · " + r.db;
    } else t = "no trainee signed in · records in " + r.db;
    set("session", "textContent", t);
    $("end-session").disabled = !m.trainee;
  }

  // --- a replay's timeline ---
  let seeking = false;
  function control(c) { if (ws && ws.readyState === 1) ws.send(JSON.stringify(c)); }
  function showTimeline(m) {
    const seek = $("r-seek");
    seek.min = m.start; seek.max = m.end;
    if (!seeking) seek.value = m.position;
    set("r-pos", "textContent", (m.position - m.start).toFixed(1) + " / " + (m.end - m.start).toFixed(1) + " s" + (m.playing ? "" : " (paused)"));
    if (document.activeElement !== $("r-speed")) $("r-speed").value = String(m.speed);
    perf.timeline = m;
  }
  if (replaySession) {
    document.body.classList.add("replay");
    $("replay-bar").hidden = false;
    $("replay-title").textContent = "REPLAY of session " + replaySession + " (nothing reaches a cab)";
    $("r-play").onclick = () => control({ play: true });
    $("r-pause").onclick = () => control({ pause: true });
    $("r-seek").addEventListener("input", () => { seeking = true; });
    $("r-seek").addEventListener("change", () => { seeking = false; control({ seek: +$("r-seek").value }); });
    $("r-speed").onchange = () => control({ speed: +$("r-speed").value });
  }

  // The station's own data, then the stream.
  fetch("api/config").then((r) => r.json()).then((c) => {
    cfg = c;
    title();
    cfg.faults.forEach((n) => {
      const b = document.createElement("button");
      b.type = "button"; b.textContent = n; b.id = "inject-" + n;
      // The set on the bus with this one changed.
      b.onclick = () => {
        const on = new Set(last && last.instructor ? last.instructor.inject : []);
        if (on.has(n)) on.delete(n); else on.add(n);
        command({ inject: [...on] });
      };
      $("inject").appendChild(b);
    });
    if (!cfg.levers) { $("keys-panel").hidden = true; }
    if (cfg.runs && !replaySession) listRuns();
    if (!replaySession) fetch("api/session").then((r) => r.json()).then(showSession).catch(() => {});
    showDriver();
    connect();
    requestAnimationFrame(frame);
  }).catch((e) => { stale("no station: " + e); });
})();
