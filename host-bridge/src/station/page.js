// The station page: the state stream over a WebSocket, drawn each display frame from the
// last states (interpolated), with plots, status, instructor controls and the trainee's
// keyboard/gamepad levers. Plain Canvas, no libraries (the machines are offline).
// Everything shown (drawing and figures) is the one state of the display frame.
"use strict";
(function () {
  const cfg = window.STATION || {};
  const token = new URLSearchParams(location.search).get("token");
  const $ = (id) => document.getElementById(id);
  // Measured here, read by the browser test: display frame intervals, and the latency from a
  // lever key's event to the display frame that first shows the cab's lever echo moved.
  // Its parts: `inputs` from the key event to its handler (the browser's input path),
  // `arrivals` to the arrival of that state, before it is displayed.
  const perf = (window.stationPerf = { frames: 0, intervals: [], latencies: [], inputs: [], arrivals: [], states: 0 });

  const states = []; // recent states, oldest first
  let offset = null; // local clock − sim time [s], smallest seen
  let last = null;
  const hist = []; // one state per 50 ms over the last minute, for the plots
  let ws = null;

  function title(t) { $("cab").textContent = "cab " + (cfg.cab || "?") + (t ? " · " + t : ""); }
  title(cfg.title);

  function connect() {
    const url = (location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws" + (token ? "?token=" + encodeURIComponent(token) : "");
    ws = new WebSocket(url);
    ws.onopen = () => { $("link").textContent = "live"; $("link").className = "ok"; };
    ws.onclose = () => { $("link").textContent = "lost, reconnecting"; $("link").className = "bad"; setTimeout(connect, 1000); };
    ws.onmessage = (ev) => {
      let m;
      try { m = JSON.parse(ev.data); } catch (e) { return; }
      if (m.type === "state") onState(m);
      else if (m.type === "score") addScore(m);
      else if (m.type === "scores") m.scores.forEach(addScore);
      else if (m.type === "run") newRun(m);
      else if (m.type === "reply" && !m.ok) say(m.error);
    };
  }

  function onState(s) {
    perf.states++;
    const now = performance.now() / 1000;
    // Time going back is a new run (or a restarted cab): the old states are not its past.
    if (last && s.t < last.t - 0.5) { states.length = 0; offset = null; }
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
  }

  // The lever echo of `s` has moved the way the pending key did.
  function moved(p, s) {
    const v = s["lever_" + p.axis];
    return (p.sign > 0 && v > p.from + 0.02) || (p.sign < 0 && v < p.from - 0.02);
  }

  // Another run started: its states start from t = 0, its scores from none.
  function newRun(m) {
    title(m.title);
    states.length = 0; hist.length = 0; offset = null; last = null; pending = null;
    while ($("scores").rows.length > 1) $("scores").deleteRow(-1);
    say("");
  }

  // Only what changed is written: the display frame's main-thread work stays small, so
  // input and stream messages wait less for it.
  const shownText = {};
  function set(id, prop, v) {
    const k = id + "." + prop;
    if (shownText[k] === v) return;
    shownText[k] = v; $(id)[prop] = v;
  }

  function status(s) {
    set("mode", "textContent", s.mode_name);
    set("s-mode", "textContent", s.mode_name);
    set("s-mode", "className", s.mode_name === "Ready" || s.mode_name === "Running" ? "ok" : "bad");
    set("frozen", "innerHTML", s.frozen ? '<b class="bad">FROZEN</b>' : "");
    set("freeze", "className", s.frozen ? "on" : "");
    set("time", "textContent", s.t.toFixed(1));
    set("trolley", "textContent", s.trolley_x.toFixed(2));
    set("rope", "textContent", s.hoist_l.toFixed(2));
    set("swing", "textContent", Math.hypot(s.phi, s.theta).toFixed(3));
    set("faults", "textContent", s.fault_names.length ? s.fault_names.join(", ") : "none");
    set("faults", "className", s.fault_names.length ? "bad" : "ok");
    set("alarms", "textContent", s.alarm_names.length ? s.alarm_names.join(", ") : "none");
    set("alarms", "className", s.alarm_names.length ? "bad" : "ok");
    set("host", "textContent", s.host_ok ? "ok" : "LOST");
    set("host", "className", s.host_ok ? "ok" : "bad");
    set("cpu", "textContent", s.cpu_load + " %");
    set("buserr", "textContent", s.bus_errors);
    set("levers", "textContent", [s.lever_hoist, s.lever_trolley, s.lever_gantry].map((v) => v.toFixed(2)).join(" / "));
    const w = s.wbv;
    set("wbv", "textContent", w.rms.toFixed(3) + " m/s² / " + w.vdv.toFixed(3) + " / " + w.a8.toFixed(3) + " m/s²");
  }

  function addScore(m) {
    const r = $("scores").insertRow(-1);
    [m.n, m.mv, m.cycle_time.toFixed(1), m.max_swing.toFixed(3), m.residual_swing.toFixed(4),
      m.landing_speed.toFixed(2) + (m.hard_landing ? " HARD" : ""), (m.align_error * 1000).toFixed(1), m.attempts, m.collisions]
      .forEach((v) => { r.insertCell(-1).textContent = v; });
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

  // --- drawing ---
  const side = $("side").getContext("2d");
  const plan = $("plan").getContext("2d");
  const plots = $("plots").getContext("2d");
  let height = 40; // suspension height estimated from the rope geometry

  function drawSide(s) {
    const c = side, W = 820, H = 380;
    const X0 = -28, X1 = 68, Z1 = 52; // metres shown
    const sx = (x) => (x - X0) / (X1 - X0) * W, sz = (z) => H - 20 - z / Z1 * (H - 30);
    c.clearRect(0, 0, W, H);
    // water and quay
    c.fillStyle = "#3f6f96"; c.fillRect(sx(18), sz(-1), W - sx(18), H);
    c.fillStyle = "#777"; c.fillRect(0, sz(0), sx(18), H - sz(0));
    // vessel: hull, hatch cover, stacks
    c.fillStyle = "#8b2b22"; c.beginPath(); c.moveTo(sx(24), sz(2)); c.lineTo(sx(64), sz(2)); c.lineTo(sx(62), sz(-4)); c.lineTo(sx(26), sz(-4)); c.fill();
    c.fillStyle = "#6b2018"; c.fillRect(sx(24), sz(8.5), sx(64) - sx(24), sz(2) - sz(8.5));
    c.fillStyle = "#555"; c.fillRect(sx(30), sz(10), sx(60) - sx(30), sz(8.5) - sz(10));
    const colours = ["#2d6b3c", "#b8872a", "#335a8a", "#8a3a3a"];
    for (let k = 0; k < 6; k++) {
      const x = 31 + k * 2.6; if (x > 42.5 && x < 47.5) continue;
      for (let j = 0; j < 1 + (k % 3); j++) { c.fillStyle = colours[(k + j) % 4]; c.fillRect(sx(x), sz(10 + 2.6 * (j + 1)), sx(x + 2.4) - sx(x), sz(10) - sz(12.5)); }
    }
    for (let k = 0; k < 4; k++) { c.fillStyle = colours[k % 4]; c.fillRect(sx(50 + k * 2.6), sz(12.6), sx(2.4) - sx(0), sz(10) - sz(12.5)); }
    // truck chassis in lane 1
    c.fillStyle = "#222"; c.fillRect(sx(3.7), sz(1.5), sx(6.3) - sx(3.7), sz(1.1) - sz(1.5));
    c.beginPath(); c.arc(sx(4.2), sz(0.5), 4, 0, 7); c.arc(sx(5.8), sz(0.5), 4, 0, 7); c.fill();
    // crane: legs, portal beam, boom and backreach
    const top = height, legW = 1.2;
    c.fillStyle = "#c9a227";
    c.fillRect(sx(-12), sz(top + 6), sx(-12 + legW) - sx(-12), sz(0) - sz(top + 6));
    c.fillRect(sx(16), sz(top + 6), sx(16 + legW) - sx(16), sz(0) - sz(top + 6));
    c.fillRect(sx(-12), sz(top + 1.5), sx(17.2) - sx(-12), sz(top - 0.5) - sz(top + 1.5));
    c.fillRect(sx(-26), sz(top + 1.2), sx(66) - sx(-26), sz(top) - sz(top + 1.2));
    c.strokeStyle = "#c9a227"; c.lineWidth = 2; c.beginPath();
    c.moveTo(sx(2), sz(top + 14)); c.lineTo(sx(60), sz(top + 1.2)); c.moveTo(sx(2), sz(top + 14)); c.lineTo(sx(-24), sz(top + 1.2));
    c.moveTo(sx(2), sz(top + 14)); c.lineTo(sx(2), sz(top)); c.stroke();
    // cab under the trolley, trolley, rope, spreader and box
    const tx = s.trolley_x;
    c.fillStyle = "#333"; c.fillRect(sx(tx - 2), sz(top + 1.8), sx(tx + 2) - sx(tx - 2), sz(top + 1.2) - sz(top + 1.8));
    c.fillStyle = "#ddd"; c.fillRect(sx(tx - 1.2), sz(top - 0.2), sx(tx + 1.2) - sx(tx - 1.2), sz(top - 2.2) - sz(top - 0.2));
    const px = s.payload_x, pz = s.payload_z;
    c.strokeStyle = "#111"; c.lineWidth = 1; c.beginPath(); c.moveTo(sx(tx), sz(top)); c.lineTo(sx(px), sz(pz)); c.stroke();
    c.save(); c.translate(sx(px), sz(pz)); c.rotate(-0); c.fillStyle = "#f2c200"; c.fillRect(-sx(1.4) + sx(0), 0, sx(1.4) - sx(-1.4), 4);
    const loaded = s.tension > 150000;
    if (loaded) { c.fillStyle = "#c23b22"; c.fillRect(sx(-1.22) - sx(0), 4, sx(1.22) - sx(-1.22), sz(0) - sz(2.6)); }
    c.restore();
    // seat stroke bar
    c.fillStyle = "#222"; c.fillRect(W - 26, 20, 10, 100);
    c.fillStyle = "#f2c200"; c.fillRect(W - 26, 70 - s.cyl_pos * 1000, 10, 3);
    c.fillStyle = "#111"; c.font = "11px sans-serif"; c.fillText("seat", W - 36, 134);
  }

  function drawPlan(s) {
    const c = plan, W = 300, H = 220;
    const X0 = -28, X1 = 68, sx = (x) => (x - X0) / (X1 - X0) * W;
    const y0 = s.gantry_y, sy = (y) => H / 2 - (y - y0) * (W / (X1 - X0));
    c.clearRect(0, 0, W, H);
    c.fillStyle = "#777"; c.fillRect(0, 0, sx(18), H);
    c.fillStyle = "#3f6f96"; c.fillRect(sx(18), 0, W, H);
    c.fillStyle = "#8b2b22"; c.fillRect(sx(24), sy(90), sx(64) - sx(24), sy(10) - sy(90));
    c.fillStyle = "#555"; c.fillRect(sx(30), sy(80), sx(60) - sx(30), sy(20) - sy(80));
    c.fillStyle = "#c9a227"; c.fillRect(sx(-26), sy(y0 + 1.5), sx(66) - sx(-26), sy(y0 - 1.5) - sy(y0 + 1.5));
    c.fillRect(sx(-12), sy(y0 + 9), 4, sy(y0 - 9) - sy(y0 + 9)); c.fillRect(sx(16), sy(y0 + 9), 4, sy(y0 - 9) - sy(y0 + 9));
    c.fillStyle = "#ddd"; c.fillRect(sx(s.trolley_x - 1.5), sy(y0 + 2), sx(3) - sx(0), sy(y0 - 2) - sy(y0 + 2));
    c.fillStyle = s.tension > 150000 ? "#c23b22" : "#f2c200";
    c.fillRect(sx(s.payload_x - 1.22), sy(s.payload_y + 6.1), sx(2.44) - sx(0), sy(s.payload_y - 6.1) - sy(s.payload_y + 6.1));
    c.fillStyle = "#111"; c.font = "11px sans-serif"; c.fillText("plan  y " + s.gantry_y.toFixed(1) + " m", 4, 12);
  }

  function drawPlots() {
    const c = plots, W = 512, H = 220;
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
    panels.forEach(([title, series], k) => {
      let lo = Infinity, hi = -Infinity;
      for (const s of hist) for (const [key, , sc] of series) { const v = s[key] * (sc || 1); lo = Math.min(lo, v); hi = Math.max(hi, v); }
      if (hi - lo < 1e-6) { lo -= 0.5; hi += 0.5; }
      const y = (v) => k * ph + ph - 4 - (v - lo) / (hi - lo) * (ph - 16);
      c.strokeStyle = "#333"; c.strokeRect(0.5, k * ph + 0.5, W - 1, ph - 1);
      for (const [key, col, sc] of series) {
        c.strokeStyle = col; c.beginPath();
        hist.forEach((s, i) => { const x = (s.t - t0) / 60 * W, v = y(s[key] * (sc || 1)); if (i) c.lineTo(x, v); else c.moveTo(x, v); });
        c.stroke();
      }
      c.fillStyle = "#9ab"; c.font = "10px sans-serif";
      c.fillText(title + "  " + lo.toFixed(3) + " … " + hi.toFixed(3), 4, k * ph + 11);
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
    const s = at(ts / 1000);
    if (s) {
      status(s);
      if (pending && moved(pending, s)) {
        perf.latencies.push(performance.now() - pending.t0);
        pending = null;
      }
      const vert = Math.sqrt(Math.max(0, s.hoist_l * s.hoist_l - (s.payload_x - s.trolley_x) ** 2 - (s.payload_y - s.gantry_y) ** 2));
      height += 0.05 * (s.payload_z + vert - height);
      drawSide(s);
      drawPlan(s);
    }
    // The plots change with the history (a point per 50 ms), not with every frame.
    const h = hist.length ? hist[hist.length - 1] : null;
    if (h !== plotted) { plotted = h; drawPlots(); }
    pollPad();
    requestAnimationFrame(frame);
  }

  // --- commands ---
  function say(t) { $("msg").textContent = t || ""; }
  function post(body) {
    const h = { "Content-Type": "application/json" };
    if (token) h["Authorization"] = "Bearer " + token;
    return fetch("/api/command", { method: "POST", headers: h, body: JSON.stringify(body) })
      .then((r) => (r.ok ? say("") : r.text().then(say)))
      .catch((e) => say(String(e)));
  }
  $("freeze").onclick = () => post({ freeze: !(last && last.frozen) });
  $("reset").onclick = () => post({ reset: true });
  $("clear").onclick = () => post({ inject: [], reset: true });
  $("wind").onclick = () => post({ wind: { mean: +$("w-mean").value, dir_deg: +$("w-dir").value, gust: +$("w-gust").value } });
  $("set-scn").onclick = () => post({ scenario: +$("scn").value });
  // The assists as a set: every change sends the boxes that are ticked.
  for (const box of $("assists").querySelectorAll("input")) {
    box.onchange = () =>
      post({ assists: [...$("assists").querySelectorAll("input:checked")].map((b) => b.value) });
  }
  // The runs on offer (sitl serve): each option's value is the command's `run`.
  function listRuns() {
    fetch("/api/runs").then((r) => r.json()).then((l) => {
      if (!l.choosable) return;
      const sel = $("run"), keep = sel.value;
      sel.textContent = "";
      const add = (group, label, run) => {
        const o = document.createElement("option");
        o.textContent = label; o.value = JSON.stringify(run); group.appendChild(o);
      };
      add(sel, "default bay", "default");
      for (const [kind, names] of [["scenario", l.scenarios], ["drill", l.drills]]) {
        if (!names.length) continue;
        const g = document.createElement("optgroup"); g.label = kind + "s";
        names.forEach((n) => add(g, n, { [kind]: n }));
        sel.appendChild(g);
      }
      if (keep) sel.value = keep;
      $("run-choice").hidden = false;
    }).catch((e) => say(String(e)));
  }
  $("start-run").onclick = () => post({ run: JSON.parse($("run").value) });
  if (cfg.runs) listRuns();
  (cfg.faults || []).forEach((n) => {
    const b = document.createElement("button");
    b.textContent = n; b.id = "inject-" + n;
    b.onclick = () => { b.classList.toggle("on"); post({ inject: [...document.querySelectorAll("#inject button.on")].map((x) => x.textContent) }); };
    $("inject").appendChild(b);
  });

  // --- trainee levers ---
  const held = new Set();
  let pad = { hoist: 0, trolley: 0, gantry: 0, lock: false, unlock: false };
  let sent = null, lastSend = 0, pending = null;
  function levers() {
    const g = held.has("Shift") ? 1 : 0.5;
    const k = (a, b) => (held.has(a) ? g : 0) - (held.has(b) ? g : 0);
    const l = {
      hoist: k("w", "s") || pad.hoist,
      trolley: k("ArrowRight", "ArrowLeft") || pad.trolley,
      gantry: k("ArrowUp", "ArrowDown") || pad.gantry,
      lock: held.has("l") || pad.lock,
      unlock: held.has("u") || pad.unlock,
    };
    return l;
  }
  // `since`: when the input that changed the levers happened (an event's timeStamp).
  function sendLevers(force, since) {
    if (!cfg.levers || !ws || ws.readyState !== 1) return;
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
    ws.send(js); sent = js; lastSend = now;
  }
  const norm = (e) => (e.key.length === 1 ? e.key.toLowerCase() : e.key);
  addEventListener("keydown", (e) => {
    if (e.target.tagName === "INPUT") return;
    const k = norm(e);
    if (k === " ") { held.clear(); e.preventDefault(); }
    else if (["ArrowLeft", "ArrowRight", "ArrowUp", "ArrowDown", "w", "s", "l", "u", "Shift"].includes(k)) { held.add(k); e.preventDefault(); }
    sendLevers(false, e.timeStamp);
  });
  addEventListener("keyup", (e) => { held.delete(norm(e)); sendLevers(false, e.timeStamp); });
  addEventListener("blur", () => { held.clear(); sendLevers(false); });
  setInterval(() => sendLevers(true), 100);

  function pollPad() {
    const gp = navigator.getGamepads ? [...navigator.getGamepads()].find((g) => g) : null;
    if (!gp) return;
    const dz = (v) => (Math.abs(v) < 0.08 ? 0 : Math.max(-1, Math.min(1, v)));
    pad = { trolley: dz(gp.axes[0] || 0), hoist: -dz(gp.axes[1] || 0), gantry: dz(gp.axes[2] || 0),
      lock: !!(gp.buttons[0] && gp.buttons[0].pressed), unlock: !!(gp.buttons[1] && gp.buttons[1].pressed) };
    $("pad").textContent = "gamepad: " + gp.id;
    sendLevers(false);
  }

  if (!cfg.levers) document.querySelector(".keys").insertAdjacentHTML("beforebegin", "<p>Levers come from the cab itself here.</p>");
  connect();
  requestAnimationFrame(frame);
})();
