// jaxcalli pad: write with Pointer Events, plan on the server, draw the plan and the ink.
//
// Samples are recorded raw, in pad units (FRAME across the square, y down), with t in seconds
// from the character's first pen-down and the pen's pressure (null for a mouse, whose 0.5 is
// not a pressure). Smoothing is for display only. The token comes from the URL's fragment and is
// sent with every POST; the server refuses requests without it.
"use strict";

const FRAME = 1000;
const $ = (id) => document.getElementById(id);
const canvas = $("pad");
const ctx = canvas.getContext("2d");

const state = {
  token: new URLSearchParams(location.hash.slice(1)).get("token") || "",
  chars: [],
  current: 0,
  active: null, // the stroke being drawn
  busy: false,
  counter: 0,
  lastTiming: "",
};

// ------------------------------------------------------------------ characters and strokes

function newCharacter() {
  state.counter += 1;
  return { name: `pad-${state.counter}`, strokes: [], t0: null, plan: null, ink: null, planId: null, version: 0 };
}

function char() { return state.chars[state.current]; }

function invalidate(c) { c.plan = null; c.ink = null; c.planId = null; c.version += 1; }

function toFrame(e) {
  const r = canvas.getBoundingClientRect();
  return [((e.clientX - r.left) * FRAME) / r.width, ((e.clientY - r.top) * FRAME) / r.height];
}

function addSample(stroke, e, c) {
  const t = (e.timeStamp - c.t0) / 1000;
  const n = stroke.t.length;
  if (n && !(t > stroke.t[n - 1])) return; // the file format needs strictly increasing times
  const [x, y] = toFrame(e);
  if (!Number.isFinite(x) || !Number.isFinite(y)) return;
  stroke.points.push([x, y]);
  stroke.t.push(t);
  if (stroke.pressure) stroke.pressure.push(Math.min(1, Math.max(0, e.pressure)));
}

function onDown(e) {
  if (state.active || (e.pointerType === "mouse" && e.button !== 0)) return;
  e.preventDefault();
  canvas.focus({ preventScroll: true });
  try { canvas.setPointerCapture(e.pointerId); } catch (_) { /* synthetic pointers cannot be captured */ }
  const c = char();
  if (c.t0 === null) c.t0 = e.timeStamp;
  state.active = { id: e.pointerId, pointer: e.pointerType || "mouse", points: [], t: [],
                   pressure: e.pointerType === "mouse" ? null : [] };
  addSample(state.active, e, c);
  invalidate(c);
  schedule();
}

function onMove(e) {
  const s = state.active;
  if (!s || e.pointerId !== s.id) return;
  e.preventDefault();
  const batch = typeof e.getCoalescedEvents === "function" ? e.getCoalescedEvents() : [];
  for (const ev of batch.length ? batch : [e]) addSample(s, ev, char());
  schedule();
}

function onUp(e) {
  const s = state.active;
  if (!s || e.pointerId !== s.id) return;
  state.active = null; // no sample from the pointerup itself: a pen reports pressure 0 there
  if (s.points.length) char().strokes.push(s);
  setStatus(`${char().strokes.length} stroke${char().strokes.length === 1 ? "" : "s"}; Plan when ready.`);
  refreshList();
  schedule();
}

for (const [type, fn] of [["pointerdown", onDown], ["pointermove", onMove], ["pointerup", onUp],
                          ["pointercancel", onUp], ["lostpointercapture", onUp]]) {
  canvas.addEventListener(type, fn);
}
canvas.addEventListener("contextmenu", (e) => e.preventDefault());

function undo() {
  const c = char();
  if (!c.strokes.length) return;
  c.strokes.pop();
  if (!c.strokes.length) c.t0 = null;
  invalidate(c);
  after(`Undone; ${c.strokes.length} stroke${c.strokes.length === 1 ? "" : "s"} left.`);
}

function clearChar() {
  const c = char();
  c.strokes = []; c.t0 = null;
  invalidate(c);
  after("Cleared.");
}

function after(message) { setStatus(message); showStats(); refreshList(); schedule(); }

// ------------------------------------------------------------------ drawing

let pending = false;
function schedule() {
  if (!pending) { pending = true; requestAnimationFrame(() => { pending = false; draw(); }); }
}

function resize() {
  const r = canvas.getBoundingClientRect();
  const dpr = window.devicePixelRatio || 1;
  canvas.width = Math.max(1, Math.round(r.width * dpr));
  canvas.height = Math.max(1, Math.round(r.height * dpr));
  schedule();
}
new ResizeObserver(resize).observe(canvas);

function grid(k) {
  ctx.strokeStyle = "#e3ded2"; ctx.lineWidth = 1 / k; ctx.setLineDash([6 / k, 6 / k]);
  ctx.beginPath();
  ctx.moveTo(FRAME / 2, 0); ctx.lineTo(FRAME / 2, FRAME); ctx.moveTo(0, FRAME / 2); ctx.lineTo(FRAME, FRAME / 2);
  ctx.moveTo(0, 0); ctx.lineTo(FRAME, FRAME); ctx.moveTo(FRAME, 0); ctx.lineTo(0, FRAME);
  ctx.stroke(); ctx.setLineDash([]);
}

function drawStroke(s, k) {
  // display smoothing: quadratic curves through the midpoints; width follows the pressure
  const p = s.points, n = p.length;
  ctx.strokeStyle = "rgba(59,130,246,0.45)"; ctx.fillStyle = ctx.strokeStyle; ctx.lineCap = "round";
  const width = (i) => (s.pressure ? 3 + 16 * s.pressure[i] : 9);
  if (n === 1) { ctx.beginPath(); ctx.arc(p[0][0], p[0][1], width(0) / 2, 0, 2 * Math.PI); ctx.fill(); return; }
  let from = p[0];
  for (let i = 1; i < n; i++) {
    const to = i === n - 1 ? p[i] : [(p[i][0] + p[i + 1][0]) / 2, (p[i][1] + p[i + 1][1]) / 2];
    ctx.lineWidth = width(i);
    ctx.beginPath(); ctx.moveTo(from[0], from[1]);
    if (i === n - 1) ctx.lineTo(to[0], to[1]); else ctx.quadraticCurveTo(p[i][0], p[i][1], to[0], to[1]);
    ctx.stroke();
    from = to;
  }
}

function drawPlan(plan, k) {
  const xy = plan.path.xy, z = plan.path.z_mm;
  for (const down of [false, true]) {
    ctx.strokeStyle = down ? "#dc2626" : "#9ca3af";
    ctx.lineWidth = (down ? 2.5 : 1.5) / k;
    ctx.setLineDash(down ? [] : [5 / k, 4 / k]);
    ctx.beginPath();
    for (let i = 1; i < xy.length; i++) {
      if ((z[i - 1] <= 0 && z[i] <= 0) !== down) continue;
      ctx.moveTo(xy[i - 1][0], xy[i - 1][1]); ctx.lineTo(xy[i][0], xy[i][1]);
    }
    ctx.stroke();
  }
  ctx.setLineDash([]);
  ctx.fillStyle = "#7f1d1d";
  for (const q of plan.turning) for (const [x, y] of q) { ctx.beginPath(); ctx.arc(x, y, 2.5 / k, 0, 2 * Math.PI); ctx.fill(); }
}

function drawInk(ink) {
  if (!ink.image) { ink.image = new Image(); ink.image.onload = schedule; ink.image.src = ink.png; return; }
  if (!ink.image.complete) return;
  const [x, y, w, h] = ink.rect;
  ctx.save();
  if (ink.flip) { ctx.translate(0, 2 * y + h); ctx.scale(1, -1); }
  ctx.imageSmoothingEnabled = true;
  ctx.drawImage(ink.image, x, y, w, h);
  ctx.restore();
}

function draw() {
  const k = canvas.width / FRAME; // device pixels per pad unit
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.fillStyle = "#fffdf7"; ctx.fillRect(0, 0, canvas.width, canvas.height);
  ctx.setTransform(k, 0, 0, k, 0, 0);
  grid(k);
  const c = char();
  if (!c) return;
  if (c.ink) drawInk(c.ink);
  for (const s of c.strokes) drawStroke(s, k);
  if (state.active) drawStroke(state.active, k);
  if (c.plan) drawPlan(c.plan, k);
}

// ------------------------------------------------------------------ server

function setStatus(message, error = false) {
  const el = $("status");
  el.textContent = message;
  el.classList.toggle("error", error);
}

async function post(path, body) {
  const response = await fetch(path, {
    method: "POST",
    headers: { "Content-Type": "application/json", "X-Jaxcalli-Token": state.token },
    body: JSON.stringify(body),
  });
  let data = null;
  try { data = await response.json(); } catch (_) { /* not JSON */ }
  if (!response.ok) throw new Error((data && data.error) || `${response.status} ${response.statusText}`);
  return data;
}

function options() {
  const num = (id) => Number($(id).value);
  const accel = $("opt-accel").value.trim();
  return { box: num("opt-box"), writing_speed: num("opt-speed"), resegment: $("opt-reseg").checked,
           max_accel: accel === "" ? null : Number(accel) };
}

function characterDoc(c) {
  return { name: c.name.normalize("NFC"), frame: { width: FRAME, height: FRAME, y_down: true },
           strokes: c.strokes.map((s) => ({ points: s.points, t: s.t, pressure: s.pressure, pointer: s.pointer })) };
}

function ready(list) {
  if (!state.token) { setStatus("This page needs its token: open the URL that jaxcalli pad printed.", true); return false; }
  if (state.busy) return false;
  const empty = list.filter((c) => !c.strokes.length);
  if (!list.length || empty.length === list.length) { setStatus("Write a character first.", true); return false; }
  const bad = list.find((c) => !validName(c.name));
  if (bad) { setStatus(`The name "${bad.name}" cannot be a file name: use letters, digits, - and _.`, true); return false; }
  return true;
}

function validName(name) { return /^[\p{L}\p{N}_-]{1,64}$/u.test(name.normalize("NFC")); }

function busy(on) {
  state.busy = on;
  for (const id of ["plan", "save", "plan-all", "save-all"]) $(id).disabled = on;
  document.body.setAttribute("aria-busy", on ? "true" : "false");
}

async function plan(list) {
  list = list.filter((c) => c.strokes.length);
  if (!ready(list)) return;
  const withInk = $("opt-ink").checked;
  busy(true);
  setStatus(list.length > 1 ? `Planning ${list.length} characters as one batch…` : "Planning…");
  const start = performance.now();
  const versions = list.map((c) => c.version); // a character changed meanwhile keeps no stale plan
  let id = null;
  try {
    const answer = await post("/api/plan", { characters: list.map(characterDoc), options: options() });
    const trip = (performance.now() - start) / 1000;
    answer.plans.forEach((p, i) => {
      if (list[i].version === versions[i]) { list[i].plan = p; list[i].ink = null; list[i].planId = answer.id; }
    });
    id = answer.id;
    state.lastTiming = `plan ${answer.seconds.plan.toFixed(2)} s on the server${answer.cached ? " (kept from before)" : ""}, ` +
                       `${trip.toFixed(2)} s from click to answer`;
    setStatus(withInk ? "Planned; simulating the flight…" : "Planned.");
    showStats(); refreshList(); schedule();
  } catch (err) {
    setStatus(`Plan failed: ${err.message}`, true);
    busy(false);
    return;
  }
  try {
    if (withInk) await fly(list, id);
  } catch (err) {
    setStatus(`Planned, but the flight simulation failed: ${err.message}`, true);
  } finally {
    busy(false);
  }
}

async function fly(list, id) {
  const start = performance.now();
  const answer = await post("/api/ink", { id });
  answer.ink.forEach((ink, i) => { if (list[i].planId === id) list[i].ink = ink; });
  const trip = (performance.now() - start) / 1000;
  state.lastTiming += `; ink ${answer.seconds.fly.toFixed(2)} s on the server, ${trip.toFixed(2)} s in all`;
  setStatus("Planned and flown.");
  showStats(); schedule();
}

async function save(list) {
  list = list.filter((c) => c.strokes.length);
  if (!ready(list)) return;
  busy(true);
  setStatus("Saving…");
  try {
    const answer = await post("/api/save", { characters: list.map(characterDoc), options: options() });
    setStatus(`Saved ${answer.files.map((f) => f.split(/[\\/]/).pop()).join(", ")}.`);
  } catch (err) {
    setStatus(`Save failed: ${err.message}`, true);
  } finally {
    busy(false);
  }
}

// ------------------------------------------------------------------ panel

const fmt = (v, scale, digits, unit) => (v === null || v === undefined ? "—" : `${(v * scale).toFixed(digits)} ${unit}`);

function showStats() {
  const c = char(), dl = $("stats");
  dl.replaceChildren();
  const rows = [];
  if (!c.plan) rows.push(["—", c.strokes.length ? "not planned yet" : "write a character, then Plan"]);
  else {
    const s = c.plan.summary;
    rows.push(["Flight time", fmt(s.duration_s, 1, 1, "s")], ["Times", s.times || "—"],
              ["Brush path to strokes", fmt(s.ink_error_m, 1e3, 1, "mm")],
              ["Peak |a|", fmt(s.peak_acceleration_norm_m_per_s2, 1, 2, "m/s²")],
              ["Lowest transit", fmt(s.min_transit_height_m, 1e3, 0, "mm")],
              ["Pen-down intervals", String(c.plan.pen.length)]);
    if (c.ink) {
      const m = c.ink.metrics;
      rows.push(["Ink IoU", fmt(m.ink_iou, 1, 2, "")], ["Tracking RMS (brush down)", fmt(m.rms_position_error_contact_mm, 1, 1, "mm")]);
    }
  }
  for (const [k, v] of rows) {
    const dt = document.createElement("dt"); dt.textContent = k;
    const dd = document.createElement("dd"); dd.textContent = v;
    dl.append(dt, dd);
  }
  $("timing").textContent = c.plan ? state.lastTiming : "";
}

function refreshList() {
  const ol = $("chars");
  ol.replaceChildren();
  state.chars.forEach((c, i) => {
    const li = document.createElement("li");
    const pick = document.createElement("button");
    pick.type = "button";
    pick.textContent = `${c.name} (${c.strokes.length} stroke${c.strokes.length === 1 ? "" : "s"}${c.plan ? ", planned" : ""})`;
    pick.className = i === state.current ? "current" : "";
    pick.setAttribute("aria-current", i === state.current ? "true" : "false");
    pick.addEventListener("click", () => select(i));
    li.append(pick);
    if (state.chars.length > 1) {
      const rm = document.createElement("button");
      rm.type = "button"; rm.className = "remove"; rm.textContent = "×";
      rm.setAttribute("aria-label", `Remove ${c.name}`);
      rm.addEventListener("click", () => remove(i));
      li.append(rm);
    }
    ol.append(li);
  });
}

function select(i) {
  state.current = i;
  $("name").value = char().name;
  $("name").removeAttribute("aria-invalid");
  after(`Editing ${char().name}.`);
}

function remove(i) {
  state.chars.splice(i, 1);
  select(Math.min(state.current, state.chars.length - 1));
}

function next() {
  state.chars.push(newCharacter());
  select(state.chars.length - 1);
  canvas.focus({ preventScroll: true });
}

$("name").addEventListener("input", (e) => {
  const c = char();
  c.name = e.target.value;
  e.target.setAttribute("aria-invalid", validName(c.name) ? "false" : "true");
  refreshList();
});
for (const id of ["opt-box", "opt-speed", "opt-accel", "opt-reseg"]) {
  $(id).addEventListener("change", () => { state.chars.forEach(invalidate); after("Options changed: plan again."); });
}
$("undo").addEventListener("click", undo);
$("clear").addEventListener("click", clearChar);
$("plan").addEventListener("click", () => plan([char()]));
$("save").addEventListener("click", () => save([char()]));
$("next").addEventListener("click", next);
$("plan-all").addEventListener("click", () => plan(state.chars));
$("save-all").addEventListener("click", () => save(state.chars));

document.addEventListener("keydown", (e) => {
  const mod = e.ctrlKey || e.metaKey;
  const typing = e.target instanceof HTMLInputElement && e.target.type !== "checkbox";
  if (mod && e.key.toLowerCase() === "z" && !typing) { e.preventDefault(); undo(); }
  else if (mod && e.key === "Enter") { e.preventDefault(); plan([char()]); }
  else if (mod && e.key.toLowerCase() === "s") { e.preventDefault(); save([char()]); }
  else if (e.altKey && e.key.toLowerCase() === "n") { e.preventDefault(); next(); }
});

async function start() {
  state.chars.push(newCharacter());
  refreshList(); showStats(); resize();
  try {
    const response = await fetch("/api/config");
    const config = await response.json();
    const o = config.options, r = config.ranges;
    for (const [id, key] of [["opt-box", "box"], ["opt-speed", "writing_speed"], ["opt-accel", "max_accel"]]) {
      $(id).min = r[key].min; $(id).max = r[key].max;
      $(id).value = o[key] === null ? "" : o[key];
    }
    $("opt-reseg").checked = o.resegment;
    setStatus(state.token ? `Write a character in the square. Saved files go to ${config.out}.`
                          : "This page needs its token: open the URL that jaxcalli pad printed.", !state.token);
  } catch (err) {
    setStatus(`Cannot reach the server: ${err.message}`, true);
  }
}
start();
