// ins cockpit: the live page (hand-written SVG and canvas; no library, nothing from elsewhere).
// Every string that comes from a topic is written with textContent, never as HTML.
// Angles (paper, INTERFACE.md): bank α positive = right side down, pitch β positive = nose up,
// heading γ positive = counter-clockwise seen from above, 0 = the initial heading.
"use strict";
(function () {
  const SVGNS = "http://www.w3.org/2000/svg";
  const PX_PER_DEG = 2.0;          // horizon pitch scale (SVG units per degree)
  const STALE_S = 2.0;             // no nav frame for this long: "no data"
  const LEVELS = ["OK", "WARN", "ERROR", "STALE"];
  const token = new URLSearchParams(location.search).get("token");

  const model = { nav: {}, gps: {}, temperature_c: null, diagnostics: [],
                  tracks: { fused: [], gps: [], truth: [] }, lastSeq: 0 };
  const cockpit = window.cockpit = {
    connected: false, frames: 0, connects: 0, model: model, fps: 0, shown: {},
    lastAnswer: null, latency_ms: null, errors: [],
  };
  const fin = (v) => typeof v === "number" && isFinite(v);  // isFinite(null) is true
  const $ = (id) => document.getElementById(id);
  const text = (id, s) => { const el = $(id); if (el.textContent !== s) el.textContent = s; };
  const num = (v, digits, unit) => !fin(v)
    ? "–" : (v >= 0 && unit === "°" ? "+" : "") + Number(v).toFixed(digits) + (unit || "");

  function svg(tag, attrs, parent) {
    const el = document.createElementNS(SVGNS, tag);
    for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, String(v));
    if (parent) parent.appendChild(el);
    return el;
  }

  function buildHorizon() {
    const ladder = $("ladder");
    for (let d = -60; d <= 60; d += 10) {
      if (d === 0) continue;
      const y = -d * PX_PER_DEG, w = (d % 20 === 0) ? 30 : 16;
      svg("line", { x1: -w, y1: y, x2: w, y2: y }, ladder);
      if (d % 20 === 0) {
        for (const x of [-w - 10, w + 10]) {
          const t = svg("text", { x: x, y: y + 2.5, "text-anchor": "middle" }, ladder);
          t.textContent = String(Math.abs(d));
        }
      }
    }
    const scale = $("bank-scale");
    for (const a of [-60, -45, -30, -20, -10, 0, 10, 20, 30, 45, 60]) {
      const len = (a % 30 === 0) ? 10 : 6;
      svg("line", { x1: 0, y1: -92, x2: 0, y2: -92 + len, transform: `rotate(${a})` }, scale);
    }
  }

  function buildCompass() {
    const card = $("compass-card");
    for (let b = 0; b < 360; b += 5) {
      const len = b % 30 === 0 ? 12 : (b % 10 === 0 ? 8 : 4);
      svg("line", { x1: 0, y1: -92, x2: 0, y2: -92 + len, transform: `rotate(${b})` }, card);
    }
    const names = { 0: "N", 90: "E", 180: "S", 270: "W" };
    for (let b = 0; b < 360; b += 30) {
      const r = 68, rad = b * Math.PI / 180;
      const t = svg("text", { x: (r * Math.sin(rad)).toFixed(2), y: (-r * Math.cos(rad)).toFixed(2),
                              transform: `rotate(${b} ${(r * Math.sin(rad)).toFixed(2)} ${(-r * Math.cos(rad)).toFixed(2)})` }, card);
      t.textContent = names[b] || String(b / 10);
      if (b === 0) t.setAttribute("class", "north");
    }
  }

  // ------------------------------------------------------------------ data
  function apply(frame) {
    cockpit.frames += 1;
    if (frame.hello) {
      for (const k of Object.keys(model.tracks)) model.tracks[k] = [];
      model.lastSeq = 0;
    }
    if (frame.nav) { model.nav = frame.nav; model.navAt = performance.now(); }
    if (frame.gps) model.gps = frame.gps;
    if ("temperature_c" in frame) model.temperature_c = frame.temperature_c;
    if (frame.diagnostics) { model.diagnostics = frame.diagnostics; dirty.diag = true; }
    if (frame.tracks) {
      if (frame.tracks_reset) for (const k of Object.keys(model.tracks)) model.tracks[k] = [];
      for (const [name, pts] of Object.entries(frame.tracks)) {
        const list = model.tracks[name] || (model.tracks[name] = []);
        for (const p of pts) if (p[0] > model.lastSeq || frame.tracks_reset || frame.hello) list.push(p);
        if (list.length > 20000) list.splice(0, list.length - 20000);
      }
      let maxSeq = model.lastSeq;
      for (const pts of Object.values(frame.tracks)) for (const p of pts) maxSeq = Math.max(maxSeq, p[0]);
      model.lastSeq = maxSeq;
      dirty.track = true;
    }
    if (frame.server_time && model.nav && model.nav.stamp) {
      cockpit.latency_ms = Date.now() - model.nav.stamp * 1000;
    }
    dirty.values = true;
    if (frame.nav) renderInstruments();  // also when animation frames are throttled
  }

  let ws = null, retryMs = 500;
  function connect() {
    const url = (location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws"
      + (token ? "?token=" + encodeURIComponent(token) : "");
    ws = new WebSocket(url);
    ws.onopen = () => {
      cockpit.connected = true; cockpit.connects += 1; retryMs = 500;
      const c = $("conn"); c.textContent = "live"; c.className = "badge ok";
    };
    ws.onmessage = (ev) => {
      try { apply(JSON.parse(ev.data)); } catch (e) { cockpit.errors.push(String(e)); }
    };
    ws.onclose = () => {
      cockpit.connected = false;
      const c = $("conn"); c.textContent = "disconnected – reconnecting"; c.className = "badge bad";
      setTimeout(connect, retryMs);
      retryMs = Math.min(4000, retryMs * 2);
    };
    ws.onerror = () => { /* onclose follows and reconnects */ };
  }

  // ------------------------------------------------------------------ buttons
  async function call(service, body, label) {
    const buttons = document.querySelectorAll(".buttons button");
    buttons.forEach((b) => { b.disabled = true; });
    const ans = $("answer");
    ans.className = "answer muted";
    ans.textContent = `calling ${label}…`;
    const headers = { "Content-Type": "application/json" };
    if (token) headers["X-Cockpit-Token"] = token;
    let result;
    try {
      const r = await fetch("/api/call/" + service, { method: "POST", headers: headers,
                                                      body: JSON.stringify(body || {}) });
      result = await r.json();
      result.http_status = r.status;
    } catch (e) {
      result = { service: label, success: false, message: "no answer: " + String(e) };
    }
    cockpit.lastAnswer = result;
    ans.className = "answer " + (result.success ? "ok" : "bad");
    ans.textContent = `${result.service || label}: ${result.success ? "success" : "failed"}`
      + (result.message ? ` – ${result.message}` : "")
      + (result.duration_s !== undefined ? ` (${result.duration_s} s)` : "");
    buttons.forEach((b) => { b.disabled = false; });
  }

  // ------------------------------------------------------------------ rendering
  const dirty = { values: true, track: true, diag: true };
  function renderInstruments() {
    const n = model.nav || {};
    const bank = fin(n.bank_deg) ? n.bank_deg : 0, pitch = fin(n.pitch_deg) ? n.pitch_deg : 0;
    const heading = fin(n.heading_deg) ? n.heading_deg : 0;
    const y = Math.max(-80, Math.min(80, pitch)) * PX_PER_DEG;
    $("horizon").setAttribute("transform", `rotate(${(-bank).toFixed(2)}) translate(0 ${y.toFixed(2)})`);
    $("bank-pointer").setAttribute("transform", `rotate(${(-bank).toFixed(2)})`);
    // heading-up card: bearing = −γ (clockwise from the initial heading, shown as N)
    $("compass-card").setAttribute("transform", `rotate(${heading.toFixed(2)})`);
    cockpit.shown = { bank_deg: n.bank_deg ?? null, pitch_deg: n.pitch_deg ?? null,
                      heading_deg: n.heading_deg ?? null, horizon_rotation_deg: -bank,
                      compass_rotation_deg: heading, stamp: n.stamp ?? null };
  }

  function renderValues() {
    const n = model.nav || {}, g = model.gps || {};
    text("bank", num(n.bank_deg, 1, "°"));
    text("pitch", num(n.pitch_deg, 1, "°"));
    text("heading", num(n.heading_deg, 1, "°"));
    text("bearing", fin(n.heading_deg)
      ? (((-n.heading_deg % 360) + 360) % 360).toFixed(0) + "°" : "–");
    text("speed", num(n.speed_m_s, 2, " m/s"));
    text("altitude", num(n.altitude_m, 1, " m"));
    text("east", num(n.east_m, 2, " m"));
    text("north", num(n.north_m, 2, " m"));
    text("up", num(n.up_m, 2, " m"));
    text("temperature", num(model.temperature_c, 2, " °C"));
    text("gps-status", g.status ? String(g.status) : "–");
    text("gps-sats", g.satellites === null || g.satellites === undefined ? "–" : String(g.satellites));
    text("gps-hdop", num(g.hdop, 2, ""));
    text("gps-age", num(g.age_s, 1, " s"));
    text("stamp", n.stamp ? "stamp " + Number(n.stamp).toFixed(2) + " s" : "stamp –");
    const ns = $("nav-state");
    text("nav-state", "nav: " + (n.nav_state ? String(n.nav_state) : "–"));
    ns.className = "badge " + (n.nav_state === "navigating" ? "ok" : (n.nav_state ? "warn" : ""));
    text("btn-righting", "Righting: " + (n.righting === true ? "on" : (n.righting === false ? "off" : "–")));
  }

  function renderDiagnostics() {
    const body = $("diag-body");
    const rows = [];
    const list = [...model.diagnostics].sort((a, b) => String(a.name).localeCompare(String(b.name)));
    for (const d of list) {
      const tr = document.createElement("tr");
      const lvl = document.createElement("span");
      const level = Number(d.level);
      lvl.className = "lvl lvl-" + (level >= 0 && level <= 3 ? level : 3);
      lvl.textContent = LEVELS[level] || String(d.level);
      const c0 = document.createElement("td"); c0.appendChild(lvl);
      const c1 = document.createElement("td"); c1.textContent = String(d.name);
      const c2 = document.createElement("td"); c2.textContent = String(d.message);
      c2.className = "diag-message";
      const c3 = document.createElement("td");
      const det = document.createElement("details");
      const sum = document.createElement("summary");
      sum.textContent = Object.keys(d.values || {}).length + " values";
      det.appendChild(sum);
      const t = document.createElement("table");
      for (const [k, v] of Object.entries(d.values || {})) {
        const r = document.createElement("tr");
        const th = document.createElement("th"); th.textContent = String(k);
        const td = document.createElement("td"); td.textContent = String(v);
        r.appendChild(th); r.appendChild(td); t.appendChild(r);
      }
      det.appendChild(t);
      c3.appendChild(det);
      tr.append(c0, c1, c2, c3);
      rows.push(tr);
    }
    // keep a details element open across updates
    const open = new Set([...body.querySelectorAll("details[open]")].map(
      (el) => el.closest("tr").children[1].textContent));
    body.replaceChildren(...rows);
    for (const tr of body.children) if (open.has(tr.children[1].textContent)) tr.querySelector("details").open = true;
  }

  function renderTrack() {
    const cv = $("track"), ctx = cv.getContext("2d");
    const W = cv.width, H = cv.height, pad = 18;
    ctx.clearRect(0, 0, W, H);
    const all = [].concat(model.tracks.fused, model.tracks.gps, model.tracks.truth);
    let minE = -5, maxE = 5, minN = -5, maxN = 5;
    for (const p of all) { minE = Math.min(minE, p[1]); maxE = Math.max(maxE, p[1]);
                           minN = Math.min(minN, p[2]); maxN = Math.max(maxN, p[2]); }
    const span = Math.max(maxE - minE, maxN - minN, 10);
    const s = Math.min((W - 2 * pad) / span, (H - 2 * pad) / span);
    const cE = (minE + maxE) / 2, cN = (minN + maxN) / 2;
    const X = (e) => W / 2 + (e - cE) * s, Y = (n) => H / 2 - (n - cN) * s;
    // grid
    const step = Math.pow(10, Math.floor(Math.log10(span / 2)));
    ctx.strokeStyle = "#222a33"; ctx.lineWidth = 1; ctx.beginPath();
    for (let e = Math.ceil((cE - span) / step) * step; e <= cE + span; e += step) { ctx.moveTo(X(e), 0); ctx.lineTo(X(e), H); }
    for (let n = Math.ceil((cN - span) / step) * step; n <= cN + span; n += step) { ctx.moveTo(0, Y(n)); ctx.lineTo(W, Y(n)); }
    ctx.stroke();
    const line = (pts, color, dash) => {
      if (!pts.length) return;
      ctx.strokeStyle = color; ctx.lineWidth = 2; ctx.setLineDash(dash); ctx.beginPath();
      pts.forEach((p, i) => { if (i === 0) ctx.moveTo(X(p[1]), Y(p[2])); else ctx.lineTo(X(p[1]), Y(p[2])); });
      ctx.stroke(); ctx.setLineDash([]);
    };
    line(model.tracks.truth, "#7bd88f", [5, 4]);
    line(model.tracks.fused, "#4fc3f7", []);
    ctx.fillStyle = "#ff9f43";
    for (const p of model.tracks.gps) { ctx.beginPath(); ctx.arc(X(p[1]), Y(p[2]), 2.5, 0, 2 * Math.PI); ctx.fill(); }
    const n = model.nav || {};
    if (fin(n.east_m) && fin(n.north_m)) {
      ctx.fillStyle = "#ffffff"; ctx.beginPath(); ctx.arc(X(n.east_m), Y(n.north_m), 4, 0, 2 * Math.PI); ctx.fill();
    }
    text("track-scale", `grid ${step} m · ${model.tracks.fused.length} fused, ${model.tracks.gps.length} GPS, ${model.tracks.truth.length} truth points`);
  }

  let fpsCount = 0, fpsT0 = performance.now();
  function frame(t) {
    requestAnimationFrame(frame);  // first: a failed draw must not end the loop
    renderInstruments();
    if (dirty.values) { dirty.values = false; renderValues(); }
    if (dirty.track) { dirty.track = false; renderTrack(); }
    if (dirty.diag) { dirty.diag = false; renderDiagnostics(); }
    const stale = !model.navAt || (performance.now() - model.navAt) / 1000 > STALE_S;
    $("stale").classList.toggle("hidden", !stale || !cockpit.connected);
    fpsCount += 1;
    if (t - fpsT0 >= 1000) {
      cockpit.fps = fpsCount * 1000 / (t - fpsT0);
      fpsCount = 0; fpsT0 = t;
      text("fps", cockpit.fps.toFixed(0) + " fps");
    }
  }

  function start() {
    buildHorizon();
    buildCompass();
    $("btn-initialize").addEventListener("click", () => call("initialize", {}, "ins/initialize"));
    $("btn-reset").addEventListener("click", () => call("reset", {}, "ins/reset"));
    $("btn-righting").addEventListener("click", () => {
      const on = model.nav && model.nav.righting === true;
      call("set_righting", { data: !on }, "ins/set_righting");
    });
    connect();
    requestAnimationFrame(frame);
  }
  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", start);
  else start();
})();
