// The centre's overview: one tile per cab from the centre's stream (every 50 ms), each a
// link to that cab's full station. Everything shown is the cabs' own state as heard on
// Zenoh; a cab silent for 0.5 s is shown lost. Text only through textContent (a cab's
// name or title is never markup). Relative addresses.
"use strict";
(function () {
  const $ = (id) => document.getElementById(id);
  const perf = (window.centrePerf = { messages: 0, intervals: [] });
  const tiles = new Map(); // cab -> its elements
  let lastMsg = 0;

  function el(tag, cls, parent) {
    const e = document.createElement(tag);
    if (cls) e.className = cls;
    if (parent) parent.appendChild(e);
    return e;
  }

  function make(cab) {
    const a = el("a", "tile", null);
    a.href = "cab/" + encodeURIComponent(cab) + "/";
    a.id = "tile-" + cab;
    const h = el("h2", "", a);
    const name = el("span", "", h); name.textContent = cab;
    const mode = el("span", "mode", h);
    const canvas = el("canvas", "", a); canvas.width = 280; canvas.height = 110;
    const t = el("table", "", a);
    const row = (label) => { const tr = el("tr", "", t); el("th", "", tr).textContent = label; return el("td", "", tr); };
    const parts = { a, mode, canvas, time: row("t / rate"), faults: row("faults"), alarms: row("alarms"),
      host: row("host link"), trainee: row("trainee"), run: row("run"), score: row("last move") };
    for (const [k, v] of Object.entries(parts)) if (v.tagName === "TD") v.dataset.k = k;
    // Kept in name order.
    const after = [...tiles.keys()].filter((c) => c > cab).sort()[0];
    $("tiles").insertBefore(a, after ? tiles.get(after).a : null);
    tiles.set(cab, parts);
    return parts;
  }

  function set(e, text, cls) {
    if (e.textContent !== text) e.textContent = text;
    if (cls !== undefined && e.className !== cls) e.className = cls;
  }

  function score(s) {
    if (!s || !s.mv) return "–";
    return "#" + s.n + " " + s.mv + " " + s.cycle_time.toFixed(1) + " s, swing " + s.max_swing.toFixed(3) +
      " rad, landing " + s.landing_speed.toFixed(2) + " m/s" + (s.hard_landing ? " HARD" : "");
  }

  // The side elevation: supports, trolley, rope and spreader (a box when locked).
  function side(cv, d) {
    const g = cv.getContext("2d");
    const W = cv.width, H = cv.height;
    g.clearRect(0, 0, W, H);
    const bay = d.bay;
    const geo = bay ? bay.geometry : { suspension_height: 50, trolley_x: [-12, 62], container: [2.438, 12.19, 2.59], spreader_height: 0 };
    const x0 = geo.trolley_x[0] - 2, x1 = geo.trolley_x[1] + 2, top = geo.suspension_height + 3;
    const k = Math.min(W / (x1 - x0), H / top);
    const X = (x) => (x - x0) * k, Y = (z) => H - z * k;
    g.fillStyle = "#556";
    g.fillRect(0, Y(0), W, H - Y(0));
    if (bay) for (const s of bay.supports) {
      g.fillStyle = s.container ? "#c8643c" : "#777";
      g.fillRect(X(s.x[0]), Y(s.top), (s.x[1] - s.x[0]) * k, Math.max(1, (s.top - (s.container ? s.top - geo.container[2] : 0)) * k));
    }
    g.strokeStyle = "#234"; g.lineWidth = 2;
    g.beginPath(); g.moveTo(X(x0), Y(geo.suspension_height)); g.lineTo(X(x1), Y(geo.suspension_height)); g.stroke();
    g.fillStyle = "#123"; g.fillRect(X(d.trolley_x) - 4, Y(geo.suspension_height) - 3, 8, 6);
    g.lineWidth = 1; g.beginPath(); g.moveTo(X(d.trolley_x), Y(geo.suspension_height)); g.lineTo(X(d.payload_x), Y(d.payload_z)); g.stroke();
    const locked = d.spreader && d.spreader.locked;
    const w = geo.container[0] * k;
    g.fillStyle = locked ? "#c8643c" : "#ffb35e";
    const h = locked ? geo.container[2] * k : 3;
    g.fillRect(X(d.payload_x) - w / 2, Y(d.payload_z), w, h);
  }

  function show(cabs) {
    let lost = 0;
    for (const c of cabs) {
      const p = tiles.get(c.cab) || make(c.cab);
      if (c.lost) lost++;
      p.a.classList.toggle("lost", c.lost);
      set(p.mode, c.lost ? "LOST" : c.mode, c.lost ? "mode bad" : c.mode === "Ready" || c.mode === "Running" ? "mode ok" : "mode bad");
      set(p.time, c.t.toFixed(1) + " s / " + c.rate_hz.toFixed(0) + " Hz" + (c.frozen ? " · FROZEN" : ""));
      set(p.faults, c.faults.length ? c.faults.join(", ") : "none", c.faults.length ? "bad" : "ok");
      set(p.alarms, c.alarms.length ? c.alarms.join(", ") : "none", c.alarms.length ? "bad" : "ok");
      set(p.host, c.host_ok ? "ok" : "LOST", c.host_ok ? "ok" : "bad");
      set(p.trainee, c.trainee || "–");
      set(p.run, c.title || "–");
      set(p.score, score(c.score));
      side(p.canvas, c.side);
    }
    set($("count"), String(cabs.length));
    set($("lost"), String(lost), lost ? "bad" : "ok");
    $("none").hidden = cabs.length > 0;
  }

  function connect() {
    const url = new URL("ws", location.href);
    url.protocol = location.protocol === "https:" ? "wss:" : "ws:";
    const ws = new WebSocket(url);
    ws.onopen = () => set($("link"), "live");
    ws.onclose = () => { document.body.classList.add("stale"); set($("link"), "lost, reconnecting"); setTimeout(connect, 1000); };
    ws.onmessage = (ev) => {
      let m;
      try { m = JSON.parse(ev.data); } catch (e) { return; }
      if (m.type !== "cabs") return;
      const now = performance.now();
      if (lastMsg) { perf.intervals.push(now - lastMsg); if (perf.intervals.length > 600) perf.intervals.shift(); }
      lastMsg = now; perf.messages++;
      document.body.classList.remove("stale");
      show(m.cabs);
    };
  }
  // A stream that stops greys the page.
  setInterval(() => { if (performance.now() - lastMsg > 1000) document.body.classList.add("stale"); }, 250);
  connect();
})();
