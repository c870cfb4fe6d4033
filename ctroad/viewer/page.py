"""The viewer's one page: the live picture, a side panel, a latency plot, key control.

Plain HTML and JavaScript in a Python string (no build step, nothing to fetch). The
picture is an ``<img>`` on the MJPEG stream; the panel and the plot follow
``/events``; held keys are sent to ``POST /cmd`` on every change and re-sent while
held (the server stops the avatar when the re-sends stop: a closed tab, a lost focus).
``window.viewer`` exposes the page's state for tests and tools.
"""

PAGE = r"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>ctroad live</title>
<style>
 body{margin:0;font:14px system-ui,sans-serif;background:#1d2228;color:#e8e8e8;display:flex;gap:12px;padding:12px}
 #view{width:640px;max-width:70vw;background:#000;display:block}
 #panel{min-width:300px} td{padding:2px 8px} td:first-child{color:#9aa}
 .k{display:inline-block;border:1px solid #667;border-radius:4px;padding:0 6px;margin:1px}
 .on{background:#4a7;color:#000} #plot{background:#11151a;border:1px solid #333}
 .bar{height:10px;background:#333;width:200px} .bar>div{height:10px;background:#4a7;width:0}
</style></head><body>
<div><img id="view" src="/stream.mjpg" alt="live view"></div>
<div id="panel">
 <h3 style="margin:0 0 6px">ctroad <span id="scene"></span></h3>
 <table>
  <tr><td>clock</td><td id="clock">–</td></tr>
  <tr><td>flow</td><td id="flow">–</td></tr>
  <tr><td>queue</td><td><div class="bar"><div id="qbar"></div></div><span id="queue">–</span></td></tr>
  <tr><td>distance</td><td id="distance">–</td></tr>
  <tr><td>progress</td><td id="progress">–</td></tr>
  <tr><td>colliding</td><td id="colliding">–</td></tr>
  <tr><td>starvations</td><td id="starv">–</td></tr>
  <tr><td>command</td><td id="cmd">stop</td></tr>
 </table>
 <p>planning latency <span style="color:#f84">■</span> vs slack <span style="color:#4af">■</span> (ms, per call)</p>
 <canvas id="plot" width="300" height="160"></canvas>
 <p><span class="k" id="k-up">↑ W</span><span class="k" id="k-down">↓ S</span>
    <span class="k" id="k-left">← A</span><span class="k" id="k-right">→ D</span> walk / turn · space stops</p>
 <p id="conn" style="color:#9aa">connecting…</p>
</div>
<script>
"use strict";
const V = window.viewer = {state: null, info: {}, calls: [], states: 0, held: new Set(), sent: 0};
const $ = id => document.getElementById(id);
const KEYS = {ArrowUp:"up", KeyW:"up", ArrowDown:"down", KeyS:"down",
              ArrowLeft:"left", KeyA:"left", ArrowRight:"right", KeyD:"right"};
const TURN = 0.8;  // rad/s, as the terminal teleop
function command() {
  const h = V.held;
  const speed = h.has("up") && !h.has("down") ? 1 : h.has("down") && !h.has("up") ? -1 : 0;
  const turn = h.has("left") && !h.has("right") ? TURN : h.has("right") && !h.has("left") ? -TURN : 0;
  return {speed, turn};
}
let last = "";
function send(force) {
  const c = command(), body = JSON.stringify(c);
  if (!force && body === last) return;
  last = body;
  for (const k of ["up", "down", "left", "right"]) $("k-" + k).classList.toggle("on", V.held.has(k));
  $("cmd").textContent = c.speed || c.turn ? `speed ${c.speed}, turn ${c.turn}` : "stop";
  fetch("/cmd", {method: "POST", headers: {"Content-Type": "application/json"}, body})
    .then(() => V.sent++).catch(() => {});
}
addEventListener("keydown", e => {
  if (e.code === "Space") { V.held.clear(); send(true); e.preventDefault(); return; }
  const k = KEYS[e.code]; if (!k) return;
  e.preventDefault();            // arrows must not scroll the page
  V.held.add(k); send(false);
});
addEventListener("keyup", e => { const k = KEYS[e.code]; if (k) { V.held.delete(k); send(false); } });
addEventListener("blur", () => { V.held.clear(); send(true); });  // a key released elsewhere never comes back
setInterval(() => { if (V.held.size) send(true); }, 150);      // keep-alive: the server lapses to stop
function fmt(x, d) { return x === null || x === undefined ? "–" : Number(x).toFixed(d); }
function show(s) {
  V.state = s; V.states++;
  $("clock").textContent = fmt(s.stamp_ns / 1e9, 2) + " s";
  $("flow").textContent = s.flow;
  const n = V.info.queue_size || 0;
  $("queue").textContent = n ? ` ${s.queue_length} / ${n}` : ` ${s.queue_length}`;
  $("qbar").style.width = n ? Math.min(100, 100 * s.queue_length / n) + "%" : "0";
  $("distance").textContent = fmt(s.distance, 2) + " m";
  $("progress").textContent = fmt(s.progress, 2) + " m";
  $("colliding").textContent = s.colliding ? "yes" : "no";
  $("starv").textContent = s.starvations;
}
function plot() {
  const c = $("plot"), g = c.getContext("2d"), w = c.width, h = c.height, pts = V.calls.slice(-120);
  g.clearRect(0, 0, w, h);
  if (!pts.length) return;
  const top = Math.max(50, ...pts.map(p => Math.max(p.latency_ms, p.slack_ms))) * 1.1;
  const x = i => pts.length < 2 ? w / 2 : i * (w - 4) / (pts.length - 1) + 2, y = v => h - 2 - v * (h - 14) / top;
  g.fillStyle = "#778"; g.font = "10px sans-serif"; g.fillText(top.toFixed(0) + " ms", 2, 10);
  for (const [key, col] of [["slack_ms", "#4af"], ["latency_ms", "#f84"]]) {
    g.strokeStyle = col; g.beginPath();
    pts.forEach((p, i) => i ? g.lineTo(x(i), y(p[key])) : g.moveTo(x(i), y(p[key]))); g.stroke();
  }
  pts.forEach((p, i) => { if (!p.success || p.latency_ms > p.slack_ms) {  // late or failed: mark it
    g.fillStyle = p.success ? "#f44" : "#ff0"; g.fillRect(x(i) - 2, y(p.latency_ms) - 2, 4, 4); } });
}
function connect() {
  const es = new EventSource("/events");
  es.addEventListener("info", e => { V.info = JSON.parse(e.data); $("scene").textContent = V.info.scene || ""; });
  es.addEventListener("state", e => show(JSON.parse(e.data)));
  es.addEventListener("latency", e => { V.calls.push(...JSON.parse(e.data)); V.calls = V.calls.slice(-240); plot(); });
  es.onopen = () => $("conn").textContent = "live";
  es.onerror = () => $("conn").textContent = "reconnecting…";   // EventSource retries by itself
}
connect();
</script></body></html>
"""
