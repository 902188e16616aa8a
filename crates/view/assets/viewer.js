// herd view: plays episode records side by side and draws learning curves, from the data
// inlined in this page (see crates/view/src/page.rs for its shape, docs/record.md for the
// record format). Plain JavaScript, no library, no network.
"use strict";
(() => {
  const RECORD_VERSION = 1; // the newest record format this viewer reads
  const PAGE_FORMAT = 1; // the page data's format (herd_view::PAGE_FORMAT)
  const $ = (id) => document.getElementById(id);
  const el = (tag, attrs = {}, ...kids) => {
    const e = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs)) {
      if (k === "class") e.className = v;
      else if (k === "text") e.textContent = v;
      else e.setAttribute(k, v);
    }
    for (const kid of kids) e.append(kid);
    return e;
  };
  const messages = [];
  function showMessage(text) {
    messages.push(text);
    $("messages").append(el("div", { class: "message", text }));
  }

  // ---------------------------------------------------------------- the page's data
  let data = { format: PAGE_FORMAT, episodes: [], runs: [], title: "herd view", generator: "" };
  try {
    data = JSON.parse($("herd-data").textContent);
  } catch (e) {
    showMessage(`This page's data cannot be read (${e.message}): write the page again with herd view.`);
  }
  if (data.format !== PAGE_FORMAT) {
    showMessage(`This page's data is format ${data.format}, and its viewer reads format ${PAGE_FORMAT}: write the page again with herd view.`);
  }
  $("title").textContent = data.title || "herd view";
  $("generator").textContent = data.generator || "";

  // ---------------------------------------------------------------- records
  const isNum = (x) => typeof x === "number" && Number.isFinite(x);
  const isVec = (a, n) => Array.isArray(a) && a.length === n && a.every(isNum);

  /** Why `rec` cannot be drawn (null when it can): the record format's version, then every
   *  field the viewer reads. */
  function recordProblem(rec) {
    if (rec === null || typeof rec !== "object") return "not an episode record (not a JSON object)";
    const version = rec.version === undefined ? 1 : rec.version;
    if (!Number.isInteger(version) || version < 1) return `version: ${JSON.stringify(rec.version)} is not a record format version`;
    if (version > RECORD_VERSION) {
      return `version: record format ${version}, and this viewer reads up to ${RECORD_VERSION}: write the page with a newer herd`;
    }
    if (!Array.isArray(rec.frames) || rec.frames.length === 0) return "frames: missing or empty (an episode has at least its first frame)";
    if (!Array.isArray(rec.steps)) return "steps: missing";
    if (rec.frames.length !== rec.steps.length + 1) {
      return `frames: ${rec.frames.length} frames for ${rec.steps.length} steps (expected one more frame than steps)`;
    }
    if (!isNum(rec.robot_radius)) return "robot_radius: missing or not a number";
    if (!isVec(rec.robot_goal, 2)) return "robot_goal: missing or not [x, y]";
    if (!Array.isArray(rec.human_radii) || !rec.human_radii.every(isNum)) return "human_radii: missing or not numbers";
    for (let k = 0; k < rec.frames.length; k++) {
      const f = rec.frames[k];
      if (!f || !isNum(f.t) || !isVec(f.robot, 4) || !Array.isArray(f.humans)) {
        return `frames[${k}]: needs t, robot [px, py, vx, vy] and humans`;
      }
      if (f.humans.length > rec.human_radii.length || !f.humans.every((h) => isVec(h, 4))) {
        return `frames[${k}].humans: each human is [px, py, vx, vy], one per human_radii`;
      }
    }
    if (typeof rec.outcome !== "string") return "outcome: missing";
    return null;
  }

  const outcomeOf = (rec) => (rec.outcome === "ReachGoal" ? "Success" : rec.outcome);
  const eventName = (ev) => (ev && ev.kind ? ev.kind : "Nothing");

  // Episodes grouped by case: a group plays its members side by side.
  const groups = new Map();
  const sources = [];
  const broken = [];
  for (const entry of data.episodes || []) {
    if (!sources.includes(entry.source)) sources.push(entry.source);
    const problem = entry.error || (entry.record ? recordProblem(entry.record) : "no record");
    if (problem) {
      const text = entry.error ? entry.error : `${entry.file}: ${problem}`;
      broken.push({ entry, text });
      showMessage(`Cannot show ${entry.file}: ${text}`);
      continue;
    }
    const rec = entry.record;
    const key = `${rec.phase} ${rec.case}`;
    if (!groups.has(key)) groups.set(key, { key, phase: rec.phase, case: rec.case, members: [] });
    groups.get(key).members.push({ entry, rec });
  }
  const groupList = [...groups.values()].sort((a, b) =>
    a.phase === b.phase ? a.case - b.case : String(a.phase).localeCompare(String(b.phase)));
  for (const g of groupList) g.members.sort((a, b) => sources.indexOf(a.entry.source) - sources.indexOf(b.entry.source));
  const failed = (g) => g.members.some((m) => outcomeOf(m.rec) !== "Success");

  // ---------------------------------------------------------------- the player
  const state = { group: null, frame: 0, playing: false, speed: 1, view: null, lanes: [] };
  const opt = (id) => $(id).checked;

  function lastFrame() {
    return state.lanes.reduce((m, l) => Math.max(m, l.rec.steps.length), 0);
  }

  function select(key) {
    const g = groups.get(key);
    if (!g) throw new Error(`no episode group ${key}`);
    pause();
    state.group = g;
    state.frame = 0;
    const lanes = $("lanes");
    lanes.replaceChildren();
    state.lanes = g.members.map((m) => {
      const canvas = el("canvas", { class: "world" });
      const status = el("div", { class: "status" });
      const thoughts = el("div", { class: "thoughts" });
      const spark = el("canvas", { class: "spark" });
      const head = el("h2", {}, el("span", { text: m.entry.source }),
        el("span", { class: "chip " + outcomeOf(m.rec), text: outcomeOf(m.rec) }),
        el("span", { class: "file", text: m.entry.file, title: m.entry.file }));
      const box = el("div", { class: "lane" }, head, canvas, status, thoughts, spark);
      lanes.append(box);
      const annotated = m.rec.steps.some((st) => st.annotation);
      const lane = { ...m, canvas, status, thoughts, spark, drawn: null, annotated, series: thoughtSeries(m.rec) };
      attachPanZoom(lane);
      return lane;
    });
    for (const li of $("cases").children) li.setAttribute("aria-current", String(li.dataset.key === key));
    $("scrub").max = String(lastFrame());
    fit();
  }

  function bounds() {
    let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
    const add = (x, y, r = 0) => {
      x0 = Math.min(x0, x - r); y0 = Math.min(y0, y - r);
      x1 = Math.max(x1, x + r); y1 = Math.max(y1, y + r);
    };
    for (const { rec } of state.lanes) {
      for (const f of rec.frames) {
        add(f.robot[0], f.robot[1], rec.robot_radius);
        f.humans.forEach((h, i) => add(h[0], h[1], rec.human_radii[i]));
      }
      add(rec.robot_goal[0], rec.robot_goal[1], 0.3);
      for (const poly of rec.obstacles || []) for (const v of poly) add(v[0], v[1]);
    }
    if (!Number.isFinite(x0)) return { cx: 0, cy: 0, w: 10, h: 10 };
    return { cx: (x0 + x1) / 2, cy: (y0 + y1) / 2, w: Math.max(x1 - x0, 1), h: Math.max(y1 - y0, 1) };
  }

  function fit() {
    const b = bounds();
    const size = state.lanes.length ? state.lanes[0].canvas.clientWidth || 400 : 400;
    state.view = { cx: b.cx, cy: b.cy, scale: (size * 0.92) / Math.max(b.w, b.h) };
    draw();
  }

  function attachPanZoom(lane) {
    const c = lane.canvas;
    let drag = null;
    c.addEventListener("wheel", (e) => {
      e.preventDefault();
      const r = c.getBoundingClientRect();
      const v = state.view;
      const wx = v.cx + (e.clientX - r.left - r.width / 2) / v.scale;
      const wy = v.cy - (e.clientY - r.top - r.height / 2) / v.scale;
      const k = Math.exp(-e.deltaY * 0.0015);
      v.scale *= k;
      v.cx = wx - (wx - v.cx) / k;
      v.cy = wy - (wy - v.cy) / k;
      draw();
    }, { passive: false });
    c.addEventListener("pointerdown", (e) => { drag = { x: e.clientX, y: e.clientY }; c.setPointerCapture(e.pointerId); });
    c.addEventListener("pointermove", (e) => {
      if (!drag) return;
      state.view.cx -= (e.clientX - drag.x) / state.view.scale;
      state.view.cy += (e.clientY - drag.y) / state.view.scale;
      drag = { x: e.clientX, y: e.clientY };
      draw();
    });
    c.addEventListener("pointerup", () => { drag = null; });
    c.addEventListener("dblclick", fit);
  }

  /** Per step, the number the thoughts' sparkline draws: a PPO policy's V(s), or a value
   *  policy's best action value. */
  function thoughtSeries(rec) {
    const vals = rec.steps.map((s) => {
      const a = s.annotation;
      if (!a) return null;
      if (isNum(a.value)) return a.value;
      if (Array.isArray(a.action_values) && a.action_values.length) return Math.max(...a.action_values);
      return null;
    });
    return vals.some((v) => v !== null) ? vals : null;
  }

  function draw() {
    for (const lane of state.lanes) drawLane(lane);
    const f = state.frame;
    $("scrub").value = String(f);
    const lead = state.lanes[0];
    const t = lead ? lead.rec.frames[Math.min(f, lead.rec.steps.length)].t : 0;
    $("clock").textContent = `step ${f}/${lastFrame()} · t = ${t.toFixed(2)} s`;
    $("play").textContent = state.playing ? "❚❚" : "▶";
  }

  const colour = (u) => { // 0 → blue, 1 → red
    const r = Math.round(40 + 200 * u), b = Math.round(220 - 180 * u);
    return `rgb(${r},70,${b})`;
  };

  /** One lane's frame: the canvas prepared, the world → pixel maps and what is drawn. */
  function scene(lane) {
    const { rec, canvas } = lane;
    const dpr = window.devicePixelRatio || 1;
    const w = canvas.clientWidth || 400, h = canvas.clientHeight || w;
    if (canvas.width !== Math.round(w * dpr)) { canvas.width = Math.round(w * dpr); canvas.height = Math.round(h * dpr); }
    const g = canvas.getContext("2d");
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.clearRect(0, 0, w, h);
    const v = state.view;
    const n = rec.steps.length;
    const fi = Math.min(state.frame, n);
    const step = fi < n ? rec.steps[fi] : null;
    return {
      g, w, h, rec, entry: lane.entry, n, fi, step, frame: rec.frames[fi], theta: heading(rec, fi),
      ann: step && opt("show-thoughts") ? step.annotation : null,
      X: (x) => w / 2 + (x - v.cx) * v.scale,
      Y: (y) => h / 2 - (y - v.cy) * v.scale,
      R: (r) => r * v.scale,
      span: Math.max(w, h) / v.scale, // metres across the canvas
    };
  }

  function drawLane(lane) {
    const s = scene(lane);
    paintGrid(s);
    paintObstacles(s);
    if (opt("show-sensor")) paintSensor(s);
    if (opt("show-goals")) paintGoals(s);
    if (opt("show-trails")) paintTrails(s);
    paintHumans(s);
    const fan = s.ann ? fanValues(s.ann) : null;
    paintPolicy(s, fan);
    paintRobot(s);
    showStatus(lane, s, fan);
  }

  function paintGrid({ g, w, h, X, Y }) { // 1 m squares, when they are large enough to help
    const v = state.view;
    if (v.scale <= 4) return;
    g.strokeStyle = "#eef0f3"; g.lineWidth = 1; g.beginPath();
    for (let x = Math.ceil(v.cx - w / 2 / v.scale); x <= v.cx + w / 2 / v.scale; x++) { g.moveTo(X(x), 0); g.lineTo(X(x), h); }
    for (let y = Math.ceil(v.cy - h / 2 / v.scale); y <= v.cy + h / 2 / v.scale; y++) { g.moveTo(0, Y(y)); g.lineTo(w, Y(y)); }
    g.stroke();
  }

  function paintObstacles({ g, rec, X, Y }) { // solids filled, walls and segments as lines
    for (const poly of rec.obstacles || []) {
      g.beginPath();
      poly.forEach((p, k) => (k ? g.lineTo(X(p[0]), Y(p[1])) : g.moveTo(X(p[0]), Y(p[1]))));
      if (poly.length > 2) { g.closePath(); g.fillStyle = signedArea(poly) > 0 ? "#c9ced6" : "rgba(0,0,0,0)"; g.fill(); }
      g.strokeStyle = "#5b6270"; g.lineWidth = poly.length > 2 ? 2 : 4; g.stroke();
    }
  }

  function paintSensor({ g, rec, frame, theta, X, Y, R, span }) { // field of view, lidar rays
    const [rx, ry] = frame.robot;
    const sensor = rec.env && rec.env.sensor;
    if (sensor && isNum(sensor.fov) && (sensor.fov < 2 * Math.PI - 1e-9 || isNum(sensor.range))) {
      const reach = isNum(sensor.range) ? sensor.range + rec.robot_radius : span;
      g.beginPath(); g.moveTo(X(rx), Y(ry));
      g.arc(X(rx), Y(ry), R(reach), -(theta + sensor.fov / 2), -(theta - sensor.fov / 2));
      g.closePath(); g.fillStyle = "rgba(255,200,60,0.12)"; g.fill();
    }
    if (!Array.isArray(frame.lidar)) return;
    g.strokeStyle = "rgba(230,120,30,0.35)"; g.lineWidth = 1; g.beginPath();
    const m = frame.lidar.length;
    frame.lidar.forEach((d, k) => {
      const a = frame.robot_theta + (k * 2 * Math.PI) / m;
      g.moveTo(X(rx), Y(ry)); g.lineTo(X(rx + d * Math.cos(a)), Y(ry + d * Math.sin(a)));
    });
    g.stroke();
  }

  function paintGoals({ g, rec, X, Y }) {
    g.strokeStyle = "rgba(46,134,171,0.45)"; g.lineWidth = 1;
    (rec.human_goals || []).forEach((p) => cross(g, X(p[0]), Y(p[1]), 4));
    star(g, X(rec.robot_goal[0]), Y(rec.robot_goal[1]), 9, "#d1495b");
  }

  function paintTrails({ g, rec, fi, frame, X, Y }) { // every path from frame 0 to this one
    const trail = (pick, colourOf) => {
      g.beginPath();
      for (let k = 0; k <= fi; k++) { const p = pick(rec.frames[k]); if (!p) continue; k ? g.lineTo(X(p[0]), Y(p[1])) : g.moveTo(X(p[0]), Y(p[1])); }
      g.strokeStyle = colourOf; g.lineWidth = 1.5; g.stroke();
    };
    frame.humans.forEach((_, i) => trail((f) => f.humans[i], "rgba(46,134,171,0.35)"));
    trail((f) => f.robot, "rgba(209,73,91,0.6)");
  }

  /** Humans as discs of their radii, filled by attention when the policy has it, dashed
   *  while the robot does not detect them; ids, velocities and attention weights. */
  function paintHumans({ g, rec, frame, ann, X, Y, R }) {
    const att = ann && Array.isArray(ann.attention) && ann.attention.length ? ann.attention : null;
    const maxAtt = att ? Math.max(...att, 1e-9) : 1;
    frame.humans.forEach((hum, i) => {
      const r = rec.human_radii[i];
      const seen = !Array.isArray(frame.detected) || frame.detected[i] !== false;
      g.beginPath(); g.arc(X(hum[0]), Y(hum[1]), R(r), 0, 2 * Math.PI);
      const a = att && isNum(att[i]) ? att[i] / maxAtt : 0.25;
      g.fillStyle = seen ? `rgba(46,134,171,${0.15 + 0.6 * a})` : "rgba(255,255,255,0)";
      g.fill();
      g.strokeStyle = seen ? "#2e86ab" : "rgba(46,134,171,0.35)"; g.lineWidth = 1.5;
      if (!seen) g.setLineDash([3, 3]);
      g.stroke(); g.setLineDash([]);
      if (opt("show-vel")) arrow(g, X(hum[0]), Y(hum[1]), X(hum[0] + hum[2]), Y(hum[1] + hum[3]), "#2e86ab");
      if (opt("show-ids")) label(g, String(i), X(hum[0]), Y(hum[1]), "#12384a");
      if (att && isNum(att[i])) label(g, att[i].toFixed(2), X(hum[0]) + R(r) + 2, Y(hum[1]) - R(r), "#7a1f2b", "left");
    });
  }

  /** The fan: each candidate action where 1 s of it would take the robot, coloured by its
   *  value or probability (low blue, high red), the best one an arrow; or a Gaussian's mean
   *  command, where it is a world-frame velocity. */
  function paintPolicy({ g, rec, entry, frame, theta, ann, X, Y }, fan) {
    const [rx, ry] = frame.robot;
    if (fan && entry.candidates.length === fan.values.length) {
      const lo = Math.min(...fan.values), hi = Math.max(...fan.values);
      const best = fan.values.indexOf(hi);
      const at = ([cx, cy]) => (entry.turn ? rotate(cx, cy, theta) : [cx, cy]);
      entry.candidates.forEach((c, k) => {
        const [vx, vy] = at(c);
        const u = hi > lo ? (fan.values[k] - lo) / (hi - lo) : 1;
        g.beginPath(); g.arc(X(rx + vx), Y(ry + vy), k === best ? 4.5 : 2.5, 0, 2 * Math.PI);
        g.fillStyle = colour(u); g.fill();
      });
      const [bx, by] = at(entry.candidates[best]);
      arrow(g, X(rx), Y(ry), X(rx + bx), Y(ry + by), colour(1));
    }
    if (ann && Array.isArray(ann.mean) && ann.mean.length === 2 && rec.env && rec.env.kinematics === "holonomic") {
      const vp = isNum(rec.env.robot_v_pref) ? rec.env.robot_v_pref : 1;
      const clip = (u) => Math.max(-1, Math.min(1, u));
      arrow(g, X(rx), Y(ry), X(rx + clip(ann.mean[0]) * vp), Y(ry + clip(ann.mean[1]) * vp), "#7a1f2b");
    }
  }

  function paintRobot({ g, rec, frame, theta, X, Y, R }) { // disc, heading, velocity
    const [rx, ry] = frame.robot;
    g.beginPath(); g.arc(X(rx), Y(ry), R(rec.robot_radius), 0, 2 * Math.PI);
    g.fillStyle = "rgba(209,73,91,0.85)"; g.fill();
    g.strokeStyle = "#7a1f2b"; g.lineWidth = 1.5; g.stroke();
    g.beginPath(); g.moveTo(X(rx), Y(ry));
    g.lineTo(X(rx + rec.robot_radius * 1.6 * Math.cos(theta)), Y(ry + rec.robot_radius * 1.6 * Math.sin(theta)));
    g.strokeStyle = "#ffffff"; g.lineWidth = 2; g.stroke();
    if (opt("show-vel")) arrow(g, X(rx), Y(ry), X(rx + frame.robot[2]), Y(ry + frame.robot[3]), "#7a1f2b");
  }

  /** The lane's time, step, event and reward, the policy's thoughts, and what the page
   *  holds as drawn (`window.herdView.state()`). */
  function showStatus(lane, { rec, entry, n, fi, step, frame, theta, ann }, fan) {
    const ended = state.frame >= n;
    const event = step ? eventName(step.event) : null;
    const dmin = step && isNum(step.event.dmin) ? ` (d_min ${step.event.dmin.toFixed(3)} m)` : "";
    const last = n ? ` (${eventName(rec.steps[n - 1].event)})` : "";
    lane.status.replaceChildren(
      `t = ${frame.t.toFixed(2)} s · step ${fi}/${n} · `,
      ended ? el("span", { class: "event " + outcomeOf(rec), text: `ended: ${outcomeOf(rec)}${last}` })
        : el("span", { class: "event " + event, text: event + dmin }),
      step ? ` · reward ${step.reward}` : "");
    lane.thoughts.textContent = ann ? thoughtsText(ann, entry, fan) : (step && lane.annotated ? "no annotation for this step" : "");
    drawSpark(lane, fi);
    lane.drawn = {
      source: entry.source, file: entry.file, frame: fi, t: frame.t, ended,
      robot: [frame.robot[0], frame.robot[1], theta], humans: frame.humans.map((q) => [q[0], q[1]]),
      event: ended ? outcomeOf(rec) : event, outcome: outcomeOf(rec),
    };
  }

  function heading(rec, k) {
    const f = rec.frames[k];
    const kin = rec.env && rec.env.kinematics;
    if (kin && kin !== "holonomic") return f.robot_theta || 0;
    const [vx, vy] = f.robot.slice(2);
    if (Math.hypot(vx, vy) > 1e-6) return Math.atan2(vy, vx);
    return k > 0 ? heading(rec, k - 1) : Math.atan2(rec.robot_goal[1] - f.robot[1], rec.robot_goal[0] - f.robot[0]);
  }
  const rotate = (x, y, a) => [x * Math.cos(a) - y * Math.sin(a), x * Math.sin(a) + y * Math.cos(a)];
  function fanValues(a) {
    if (Array.isArray(a.action_values) && a.action_values.length) return { kind: "value", values: a.action_values };
    if (Array.isArray(a.probs) && a.probs.length) return { kind: "probability", values: a.probs };
    return null;
  }
  function thoughtsText(a, entry, fan) {
    const parts = [];
    if (isNum(a.value)) parts.push(`V(s) = ${a.value.toFixed(3)}`);
    if (fan) {
      const best = fan.values.indexOf(Math.max(...fan.values));
      parts.push(`${fan.values.length} actions, best #${best}: ${fan.kind} ${fan.values[best].toFixed(3)}`);
    }
    if (Array.isArray(a.mean)) parts.push(`mean (${a.mean.map((x) => x.toFixed(2)).join(", ")})`);
    if (Array.isArray(a.std)) parts.push(`σ (${a.std.map((x) => x.toFixed(2)).join(", ")})`);
    if (Array.isArray(a.attention) && a.attention.length) {
      const top = a.attention.indexOf(Math.max(...a.attention));
      parts.push(`most attended: human ${top} (${a.attention[top].toFixed(2)})`);
    }
    return parts.join(" · ");
  }
  function drawSpark(lane, fi) {
    const c = lane.spark, s = lane.series;
    c.hidden = !s;
    if (!s) return;
    const dpr = window.devicePixelRatio || 1, w = c.clientWidth || 300, h = c.clientHeight || 60;
    if (c.width !== Math.round(w * dpr)) { c.width = Math.round(w * dpr); c.height = Math.round(h * dpr); }
    const g = c.getContext("2d");
    g.setTransform(dpr, 0, 0, dpr, 0, 0); g.clearRect(0, 0, w, h);
    const vals = s.filter(isNum), lo = Math.min(...vals), hi = Math.max(...vals);
    const X = (k) => 4 + ((w - 8) * k) / Math.max(s.length - 1, 1);
    const Y = (y) => h - 12 - ((h - 20) * (y - lo)) / (hi - lo || 1);
    g.beginPath(); let on = false;
    s.forEach((y, k) => { if (!isNum(y)) { on = false; return; } on ? g.lineTo(X(k), Y(y)) : g.moveTo(X(k), Y(y)); on = true; });
    g.strokeStyle = "#2e3a59"; g.lineWidth = 1.2; g.stroke();
    g.strokeStyle = "#d1495b"; g.beginPath(); g.moveTo(X(fi), 0); g.lineTo(X(fi), h); g.stroke();
    g.fillStyle = "#6b7280"; g.font = "10px system-ui";
    g.fillText(`${lane.rec.steps.some((st) => st.annotation && isNum(st.annotation.value)) ? "V(s)" : "best action value"} over the episode`, 4, h - 1);
  }
  function signedArea(poly) {
    let a = 0;
    for (let i = 0; i < poly.length; i++) { const p = poly[i], q = poly[(i + 1) % poly.length]; a += p[0] * q[1] - q[0] * p[1]; }
    return a / 2;
  }
  function cross(g, x, y, s) { g.beginPath(); g.moveTo(x - s, y - s); g.lineTo(x + s, y + s); g.moveTo(x - s, y + s); g.lineTo(x + s, y - s); g.stroke(); }
  function star(g, x, y, r, fill) {
    g.beginPath();
    for (let k = 0; k < 10; k++) { const a = -Math.PI / 2 + (k * Math.PI) / 5, q = k % 2 ? r * 0.45 : r; g.lineTo(x + q * Math.cos(a), y + q * Math.sin(a)); }
    g.closePath(); g.fillStyle = fill; g.fill();
  }
  function arrow(g, x0, y0, x1, y1, c) {
    const a = Math.atan2(y1 - y0, x1 - x0), L = Math.hypot(x1 - x0, y1 - y0);
    if (L < 1) return;
    g.strokeStyle = c; g.fillStyle = c; g.lineWidth = 1.5;
    g.beginPath(); g.moveTo(x0, y0); g.lineTo(x1, y1); g.stroke();
    g.beginPath(); g.moveTo(x1, y1);
    g.lineTo(x1 - 7 * Math.cos(a - 0.4), y1 - 7 * Math.sin(a - 0.4));
    g.lineTo(x1 - 7 * Math.cos(a + 0.4), y1 - 7 * Math.sin(a + 0.4)); g.closePath(); g.fill();
  }
  function label(g, text, x, y, c, align = "center") {
    g.font = "11px system-ui"; g.fillStyle = c; g.textAlign = align; g.textBaseline = "middle"; g.fillText(text, x, y);
  }

  // playback
  let last = null, acc = 0;
  function dt() {
    const f = state.lanes.length ? state.lanes[0].rec.frames : [];
    return f.length > 1 ? f[1].t - f[0].t : 0.25;
  }
  function tick(now) {
    if (!state.playing) return;
    if (last !== null) acc += ((now - last) / 1000) * state.speed;
    last = now;
    while (acc >= dt() && state.frame < lastFrame()) { acc -= dt(); state.frame++; }
    if (state.frame >= lastFrame()) { state.playing = false; }
    draw();
    if (state.playing) requestAnimationFrame(tick);
  }
  function play() {
    if (!state.lanes.length) return;
    if (state.frame >= lastFrame()) state.frame = 0;
    state.playing = true; last = null; acc = 0;
    requestAnimationFrame(tick);
    draw();
  }
  function pause() { state.playing = false; if (state.lanes.length) draw(); }
  function seek(f) { state.frame = Math.max(0, Math.min(lastFrame(), Math.round(f))); draw(); }

  $("play").onclick = () => (state.playing ? pause() : play());
  $("first").onclick = () => { pause(); seek(0); };
  $("last").onclick = () => { pause(); seek(lastFrame()); };
  $("back").onclick = () => { pause(); seek(state.frame - 1); };
  $("forward").onclick = () => { pause(); seek(state.frame + 1); };
  $("scrub").oninput = (e) => { pause(); seek(Number(e.target.value)); };
  $("speed").onchange = (e) => { state.speed = Number(e.target.value); };
  $("fit").onclick = fit;
  for (const id of ["show-trails", "show-goals", "show-vel", "show-ids", "show-sensor", "show-thoughts"]) $(id).onchange = draw;
  document.addEventListener("keydown", (e) => {
    if (currentTab !== "episodes" || e.target.tagName === "INPUT" && e.target.type !== "range" && e.target.type !== "checkbox") return;
    const keys = { " ": () => (state.playing ? pause() : play()), ArrowLeft: () => $("back").onclick(), ArrowRight: () => $("forward").onclick(), Home: () => $("first").onclick(), End: () => $("last").onclick() };
    if (keys[e.key]) { e.preventDefault(); keys[e.key](); }
  });

  // the index
  function buildIndex() {
    const filter = document.querySelector('input[name="filter"]:checked').value;
    const list = $("cases");
    list.replaceChildren();
    for (const b of broken) {
      list.append(el("li", { class: "broken", title: b.text }, el("div", { text: b.entry.file.split("/").pop() }),
        el("div", { class: "chips" }, el("span", { class: "chip Error", text: "unreadable" }))));
    }
    let shown = 0;
    for (const g of groupList) {
      if (filter === "failures" && !failed(g)) continue;
      shown++;
      const chips = el("div", { class: "chips" }, ...g.members.map((m) =>
        el("span", { class: "chip " + outcomeOf(m.rec), title: m.entry.source, text: (sources.length > 1 ? m.entry.source + ": " : "") + outcomeOf(m.rec) })));
      const li = el("li", { "data-key": g.key }, el("div", { text: `${g.phase} case ${g.case}` }), chips);
      li.onclick = () => select(g.key);
      if (state.group && state.group.key === g.key) li.setAttribute("aria-current", "true");
      list.append(li);
    }
    $("index-count").textContent = `${shown} of ${groupList.length}`;
  }
  for (const r of document.querySelectorAll('input[name="filter"]')) r.onchange = buildIndex;

  // ---------------------------------------------------------------- learning curves
  const palette = ["#d1495b", "#2e86ab", "#edae49", "#00798c", "#7b2cbf", "#3d5a80", "#8d6a9f", "#5f0f40"];
  const curves = { runs: [], charts: [], hiddenRuns: new Set(), shownSeries: new Set(), x0: null, x1: null, smooth: 100 };
  const DEFAULT_SERIES = new Set(["success", "collision", "timeout", "success_rate", "collision_rate", "timeout_rate",
    "nav_time", "discounted_reward", "mean_return", "loss", "value_loss", "policy_loss", "entropy", "time"]);
  const SMOOTHED = new Set(["train.csv", "updates.csv"]);

  /** Every run's series: numbers columns as written, words columns (outcome) as one 0/1
   *  series per word (success, collision, timeout). x is each log's first column. */
  function buildSeries() {
    const byName = new Map();
    (data.runs || []).forEach((run, r) => {
      for (const log of run.logs) {
        const xcol = log.columns[0];
        if (!xcol || !xcol.values) continue;
        const xs = xcol.values;
        const add = (name, ys) => {
          const key = `${log.file} · ${name}`;
          if (!byName.has(key)) byName.set(key, { key, file: log.file, name, lines: [] });
          byName.get(key).lines.push({ run: r, xs, ys });
        };
        for (const col of log.columns.slice(1)) {
          if (col.values) add(col.name, col.values);
          else if (col.levels) {
            // An outcome column has its three rates even before a level first appears.
            const levels = col.name === "outcome" ? [...new Set(["ReachGoal", "Collision", "Timeout", ...col.levels])] : col.levels;
            for (const lvl of levels) {
              const k = col.levels.indexOf(lvl);
              add(lvl === "ReachGoal" ? "success" : lvl.toLowerCase(), col.codes.map((c) => (c === k ? 1 : 0)));
            }
          }
        }
      }
    });
    curves.runs = data.runs || [];
    const first = ["success", "collision", "timeout"];
    const rank = (c) => (first.includes(c.name) ? first.indexOf(c.name) : first.length);
    curves.charts = [...byName.values()].sort((a, b) =>
      (a.file === b.file ? 0 : (SMOOTHED.has(a.file) ? -1 : 1)) || rank(a) - rank(b));
    for (const c of curves.charts) if (DEFAULT_SERIES.has(c.name)) curves.shownSeries.add(c.key);
  }

  function rolling(ys, k) {
    if (k <= 1) return ys;
    const out = new Array(ys.length); let sum = 0, cnt = 0;
    const q = [];
    for (let i = 0; i < ys.length; i++) {
      const y = ys[i]; q.push(y); if (isNum(y)) { sum += y; cnt++; }
      if (q.length > k) { const o = q.shift(); if (isNum(o)) { sum -= o; cnt--; } }
      out[i] = cnt ? sum / cnt : null;
    }
    return out;
  }

  function buildCurves() {
    buildSeries();
    const legend = $("run-legend");
    legend.replaceChildren();
    curves.runs.forEach((run, r) => {
      const b = el("button", { type: "button", "aria-pressed": "true", title: run.path },
        el("span", { class: "swatch", style: `background:${palette[r % palette.length]}` }), run.label);
      b.onclick = () => {
        if (curves.hiddenRuns.has(r)) curves.hiddenRuns.delete(r); else curves.hiddenRuns.add(r);
        b.setAttribute("aria-pressed", String(!curves.hiddenRuns.has(r)));
        drawCharts();
      };
      legend.append(b);
    });
    const list = $("series-list");
    list.replaceChildren();
    for (const c of curves.charts) {
      const box = el("input", { type: "checkbox" });
      box.checked = curves.shownSeries.has(c.key);
      box.onchange = () => { if (box.checked) curves.shownSeries.add(c.key); else curves.shownSeries.delete(c.key); layoutCharts(); };
      list.append(el("label", {}, box, " " + c.key));
    }
    layoutCharts();
  }

  function layoutCharts() {
    const box = $("charts");
    box.replaceChildren();
    if (!curves.charts.length) box.append(el("div", { class: "empty", text: "No learning curves: name a run folder (with its train.csv or updates.csv)." }));
    for (const c of curves.charts) {
      if (!curves.shownSeries.has(c.key)) continue;
      const canvas = el("canvas");
      const tip = el("div", { class: "tip", hidden: "" });
      const div = el("div", { class: "chart", "data-key": c.key }, el("h3", { text: c.key }), canvas, tip);
      box.append(div);
      c.canvas = canvas; c.tip = tip;
      attachChart(c);
    }
    drawCharts();
  }

  function chartLines(c) {
    const k = SMOOTHED.has(c.file) ? curves.smooth : 1;
    return c.lines.filter((l) => !curves.hiddenRuns.has(l.run)).map((l) => ({ ...l, ys: rolling(l.ys, k) }));
  }

  function xRange() {
    let lo = Infinity, hi = -Infinity;
    for (const c of curves.charts) for (const l of c.lines) for (const x of l.xs) { if (isNum(x)) { lo = Math.min(lo, x); hi = Math.max(hi, x); } }
    if (!Number.isFinite(lo)) return [0, 1];
    return [curves.x0 ?? lo, curves.x1 ?? (hi > lo ? hi : lo + 1)];
  }

  function frameOf(c) {
    const dpr = window.devicePixelRatio || 1, w = c.canvas.clientWidth || 400, h = c.canvas.clientHeight || 200;
    const pad = { l: 48, r: 8, t: 6, b: 20 };
    const [x0, x1] = xRange();
    const lines = chartLines(c);
    let lo = Infinity, hi = -Infinity;
    for (const l of lines) l.xs.forEach((x, i) => { const y = l.ys[i]; if (isNum(y) && x >= x0 && x <= x1) { lo = Math.min(lo, y); hi = Math.max(hi, y); } });
    if (!Number.isFinite(lo)) { lo = 0; hi = 1; }
    if (hi - lo < 1e-12) { hi += 0.5; lo -= 0.5; }
    const X = (x) => pad.l + ((w - pad.l - pad.r) * (x - x0)) / (x1 - x0);
    const Y = (y) => pad.t + ((h - pad.t - pad.b) * (hi - y)) / (hi - lo);
    const Xinv = (px) => x0 + ((px - pad.l) * (x1 - x0)) / (w - pad.l - pad.r);
    return { dpr, w, h, pad, x0, x1, lo, hi, X, Y, Xinv, lines };
  }

  function drawChart(c, hoverX = null, dragFrom = null) {
    const f = frameOf(c), g = c.canvas.getContext("2d");
    if (c.canvas.width !== Math.round(f.w * f.dpr)) { c.canvas.width = Math.round(f.w * f.dpr); c.canvas.height = Math.round(f.h * f.dpr); }
    g.setTransform(f.dpr, 0, 0, f.dpr, 0, 0); g.clearRect(0, 0, f.w, f.h);
    g.strokeStyle = "#d7dbe2"; g.lineWidth = 1; g.strokeRect(f.pad.l, f.pad.t, f.w - f.pad.l - f.pad.r, f.h - f.pad.t - f.pad.b);
    g.fillStyle = "#6b7280"; g.font = "10px system-ui"; g.textBaseline = "middle"; g.textAlign = "right";
    for (const y of [f.lo, (f.lo + f.hi) / 2, f.hi]) g.fillText(fmt(y), f.pad.l - 4, f.Y(y));
    g.textAlign = "center"; g.textBaseline = "top";
    for (const x of [f.x0, (f.x0 + f.x1) / 2, f.x1]) g.fillText(fmt(x), f.X(x), f.h - f.pad.b + 4);
    g.save(); g.beginPath(); g.rect(f.pad.l, f.pad.t, f.w - f.pad.l - f.pad.r, f.h - f.pad.t - f.pad.b); g.clip();
    for (const l of f.lines) {
      const col = palette[l.run % palette.length];
      g.strokeStyle = col; g.fillStyle = col; g.lineWidth = 1.4; g.beginPath(); let on = false;
      const dots = l.xs.length <= 200;
      l.xs.forEach((x, i) => {
        const y = l.ys[i];
        if (!isNum(y) || !isNum(x)) { on = false; return; }
        on ? g.lineTo(f.X(x), f.Y(y)) : g.moveTo(f.X(x), f.Y(y)); on = true;
      });
      g.stroke();
      if (dots) l.xs.forEach((x, i) => { const y = l.ys[i]; if (isNum(y)) { g.beginPath(); g.arc(f.X(x), f.Y(y), 2, 0, 2 * Math.PI); g.fill(); } });
    }
    if (dragFrom !== null && hoverX !== null) { g.fillStyle = "rgba(46,134,171,0.15)"; g.fillRect(Math.min(dragFrom, hoverX), f.pad.t, Math.abs(hoverX - dragFrom), f.h); }
    if (hoverX !== null) { g.strokeStyle = "#6b7280"; g.beginPath(); g.moveTo(hoverX, f.pad.t); g.lineTo(hoverX, f.h - f.pad.b); g.stroke(); }
    g.restore();
    return f;
  }
  const fmt = (v) => {
    const a = Math.abs(v);
    if (a >= 1e6) return `${Number((v / 1e6).toFixed(2))}M`;
    if (a >= 1e4) return `${Number((v / 1e3).toFixed(1))}k`;
    if (a < 0.01 && v !== 0) return v.toExponential(2);
    return Number(v.toFixed(3)).toString();
  };

  /** Each visible run's value at the row nearest `x`. */
  function valuesAt(c, x) {
    return chartLines(c).map((l) => {
      let best = -1, bd = Infinity;
      l.xs.forEach((xi, i) => { const d = Math.abs(xi - x); if (d < bd && isNum(l.ys[i])) { bd = d; best = i; } });
      return best < 0 ? null : { run: curves.runs[l.run].label, x: l.xs[best], y: l.ys[best] };
    }).filter(Boolean);
  }

  function attachChart(c) {
    let dragFrom = null;
    const pos = (e) => e.clientX - c.canvas.getBoundingClientRect().left;
    c.canvas.addEventListener("pointermove", (e) => {
      const px = pos(e), f = drawChart(c, px, dragFrom), x = f.Xinv(px);
      const vals = valuesAt(c, x);
      c.tip.hidden = !vals.length;
      c.tip.replaceChildren(...vals.map((v) => el("div", { text: `${v.run}: ${fmt(v.y)} at ${fmt(v.x)}` })));
      c.tip.style.left = `${Math.min(px + 12, f.w - 160)}px`; c.tip.style.top = "24px";
    });
    c.canvas.addEventListener("pointerleave", () => { c.tip.hidden = true; drawChart(c); });
    c.canvas.addEventListener("pointerdown", (e) => { dragFrom = pos(e); });
    c.canvas.addEventListener("pointerup", (e) => {
      const f = frameOf(c), a = dragFrom, b = pos(e);
      dragFrom = null;
      if (a !== null && Math.abs(b - a) > 4) { zoomTo(f.Xinv(Math.min(a, b)), f.Xinv(Math.max(a, b))); }
    });
    c.canvas.addEventListener("wheel", (e) => {
      e.preventDefault();
      const f = frameOf(c), x = f.Xinv(pos(e)), k = Math.exp(e.deltaY * 0.0015);
      zoomTo(x - (x - f.x0) * k, x + (f.x1 - x) * k);
    }, { passive: false });
    c.canvas.addEventListener("dblclick", () => zoomTo(null, null));
  }
  function zoomTo(x0, x1) { curves.x0 = x0; curves.x1 = x1; drawCharts(); }
  function drawCharts() { for (const c of curves.charts) if (c.canvas && curves.shownSeries.has(c.key) && c.canvas.isConnected) drawChart(c); }
  $("smooth").oninput = (e) => { curves.smooth = Number(e.target.value); $("smooth-value").textContent = e.target.value; drawCharts(); };
  $("smooth-value").textContent = $("smooth").value;
  $("curve-reset").onclick = () => zoomTo(null, null);

  // ---------------------------------------------------------------- tabs and start
  let currentTab = null;
  function tab(name) {
    currentTab = name;
    for (const b of document.querySelectorAll(".tab")) b.setAttribute("aria-selected", String(b.dataset.tab === name));
    $("episodes").hidden = name !== "episodes";
    $("curves").hidden = name !== "curves";
    if (name === "episodes" && state.lanes.length) fit();
    if (name === "curves") drawCharts();
  }
  for (const b of document.querySelectorAll(".tab")) b.onclick = () => tab(b.dataset.tab);
  const hasEpisodes = groupList.length > 0 || broken.length > 0;
  const hasCurves = (data.runs || []).length > 0;
  document.querySelector('[data-tab="episodes"]').disabled = !hasEpisodes;
  document.querySelector('[data-tab="curves"]').disabled = !hasCurves;
  buildIndex();
  if (hasCurves) buildCurves();
  if (!hasEpisodes && !hasCurves && !messages.length) showMessage("This page has no episodes and no learning curves: name records, a folder of records or a run folder.");
  tab(hasEpisodes ? "episodes" : "curves");
  if (groupList.length) select(groupList[0].key);
  window.addEventListener("resize", () => { if (currentTab === "episodes") draw(); else drawCharts(); });

  /** What the browser tests drive and read: the state the page draws, never recomputed. */
  window.herdView = {
    ready: true,
    recordVersion: RECORD_VERSION,
    messages: () => [...messages],
    groups: () => groupList.map((g) => ({ key: g.key, phase: g.phase, case: g.case, sources: g.members.map((m) => m.entry.source), outcomes: g.members.map((m) => outcomeOf(m.rec)) })),
    select, seek, play, pause, tab,
    playing: () => state.playing,
    frame: () => state.frame,
    lastFrame,
    state: () => ({ group: state.group && state.group.key, frame: state.frame, lanes: state.lanes.map((l) => l.drawn) }),
    charts: () => curves.charts.filter((c) => curves.shownSeries.has(c.key)).map((c) => ({ key: c.key, runs: c.lines.map((l) => curves.runs[l.run].label), points: c.lines.map((l) => l.xs.length) })),
    valuesAt: (key, x) => { const c = curves.charts.find((q) => q.key === key); return c ? valuesAt(c, x) : null; },
  };
})();
