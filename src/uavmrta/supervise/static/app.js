// uavmrta supervision page: draws the scene (/api/scene), then either plays a replay
// (/api/replay) or follows a live fleet by server-sent events (/api/events), as /api/session says.
// Map coordinates are the mission's ENU metres; the world group flips north up.
"use strict";

const SVG = "http://www.w3.org/2000/svg";
// Why the fleet's NeighbourTable drops a datagram (uavmrta.fleet.mesh.DROP_REASONS).
const DROP_REASONS = ["malformed", "unauthenticated", "foreign", "duplicate", "stale"];
const PALETTE = ["#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#666666"];

function el(name, attrs, parent) {
  const node = document.createElementNS(SVG, name);
  for (const [k, v] of Object.entries(attrs || {})) node.setAttribute(k, v);
  if (parent) parent.appendChild(node);
  return node;
}

function html(name, attrs, text, parent) {
  const node = document.createElement(name);
  for (const [k, v] of Object.entries(attrs || {})) node.setAttribute(k, v);
  if (text !== undefined) node.textContent = text;
  if (parent) parent.appendChild(node);
  return node;
}

// A colour swatch set through the CSSOM: the page's Content-Security-Policy (default-src
// 'self') refuses style attributes, and no data ever reaches the page as markup.
function swatch(colour, parent) {
  const node = html("span", { class: "swatch" }, undefined, parent);
  node.style.background = colour;
  return node;
}

function clockText(t) {
  const m = Math.floor(t / 60);
  const s = t - 60 * m;
  return `T+${String(m).padStart(2, "0")}:${s.toFixed(1).padStart(4, "0")}`;
}

// Index of the last sample at or before t (0 before the first).
function sampleAt(times, t) {
  let lo = 0, hi = times.length - 1;
  if (hi < 0 || t <= times[0]) return 0;
  if (t >= times[hi]) return hi;
  while (hi - lo > 1) {
    const mid = (lo + hi) >> 1;
    if (times[mid] <= t) lo = mid; else hi = mid;
  }
  return lo;
}

function positionAt(track, t) {
  const i = sampleAt(track.t, t);
  const j = Math.min(i + 1, track.t.length - 1);
  const span = track.t[j] - track.t[i];
  const f = span > 0 ? Math.min(Math.max((t - track.t[i]) / span, 0), 1) : 0;
  return {
    i,
    east: track.east[i] + f * (track.east[j] - track.east[i]),
    north: track.north[i] + f * (track.north[j] - track.north[i]),
    battery: track.battery[i] + f * (track.battery[j] - track.battery[i]),
  };
}

function drawScene(scene) {
  const g = scene.grid;
  const width = g.nx * g.cell_size, height = g.ny * g.cell_size;
  const map = document.getElementById("map");
  const pad = g.cell_size;
  map.setAttribute("viewBox", `${-pad} ${-pad} ${width + 2 * pad} ${height + 2 * pad}`);
  document.getElementById("world").setAttribute("transform", `translate(0 ${height}) scale(1 -1)`);
  const cells = document.getElementById("cells");
  el("rect", { class: "cell-free", x: 0, y: 0, width, height }, cells);
  drawBackground(scene.background);
  g.rows.forEach((row, r) => {
    const y = (g.ny - 1 - r) * g.cell_size;  // rows are north first
    let x = 0;
    while (x < row.length) {
      if (row[x] !== "#") { x++; continue; }
      let end = x;
      while (end < row.length && row[end] === "#") end++;
      el("rect", { class: "cell-blocked", x: x * g.cell_size, y, width: (end - x) * g.cell_size,
                   height: g.cell_size }, cells);
      x = end;
    }
  });
  const obstacles = document.getElementById("obstacles");
  scene.obstacles.forEach((o, n) => {
    el("circle", { class: "obstacle", "data-obstacle": n, cx: o.east, cy: o.north, r: o.radius,
                   "stroke-width": 0.3 }, obstacles);
  });
  const colour = Object.fromEntries(scene.measurements.map((m) => [m.id, m.color || "#444"]));
  const sites = document.getElementById("sites");
  for (const s of scene.sites) {
    const group = el("g", { class: s.depot ? "site depot-site" : "site", "data-site": s.id }, sites);
    el("title", {}, group).textContent =
      `${s.id}${s.depot ? " (depot)" : ""}: ${s.measurements.join(", ") || "no task"}`;
    if (s.depot) {
      const half = Math.max(s.radius * 0.6, 2);
      el("rect", { class: "depot", x: s.east - half, y: s.north - half, width: 2 * half,
                   height: 2 * half }, group);
    } else {
      el("circle", { class: "site-core", cx: s.east, cy: s.north, r: s.radius,
                     fill: colour[s.measurements[0]] || "#444", "fill-opacity": 0.15 }, group);
      s.measurements.forEach((m, k) => {
        el("circle", { class: "site-ring", "data-measurement": m, cx: s.east, cy: s.north,
                       r: s.radius + 0.9 * k, stroke: colour[m] || "#444", "stroke-width": 0.8 },
           group);
      });
    }
    // Above the markers and trails (#labels is drawn last), with a halo: never covered.
    const label = el("text", { class: "site-label", "data-site": s.id, x: 0, y: 0, "font-size": 3.5,
      "text-anchor": "middle",
      transform: `translate(${s.east} ${s.north + s.radius + 2.5 + 0.9 * s.measurements.length}) scale(1 -1)` },
      document.getElementById("labels"));
    label.textContent = s.id;
  }
  drawScaleAndNorth(width, height, pad);
  const legend = document.getElementById("legend");
  for (const m of scene.measurements) {
    const li = html("li", { "data-measurement": m.id }, undefined, legend);
    swatch(colour[m.id], li);
    li.appendChild(document.createTextNode(`${m.id} ${m.name && m.name !== m.id ? m.name : ""}`));
  }
  const extra = [["#546e7a", "obstacle cells"], ["rgba(120,120,120,0.5)", "obstacles"], ["#000", "depot"]];
  for (const [c, text] of extra) {
    const li = html("li", {}, undefined, legend);
    swatch(c, li);
    li.appendChild(document.createTextNode(text));
  }
}

// The mission's georeferenced picture under the map (its corners in ENU metres), served by
// this page's own server; the world group is flipped north up, so the picture is flipped back.
function drawBackground(background) {
  if (!background) return;
  const group = document.getElementById("background");
  const { west, south, east, north } = background;
  el("image", { id: "background-image", href: background.url, x: west, y: -north,
                width: east - west, height: north - south, preserveAspectRatio: "none",
                transform: "scale(1 -1)" }, group);
  document.body.classList.add("has-background");
}

// A scale bar (1, 2 or 5 x 10^k metres, at most a quarter of the map) at the bottom left and a
// north arrow at the top right, in the unflipped overlay: map units are metres, north is up.
function drawScaleAndNorth(width, height, pad) {
  const overlay = document.getElementById("overlay");
  const size = Math.max(width, height) / 45;
  const quarter = width / 4, decade = 10 ** Math.floor(Math.log10(quarter));
  const metres = [5, 2, 1].map((k) => k * decade).find((m) => m <= quarter);
  const bar = el("g", { id: "scale-bar", "data-metres": metres,
                        transform: `translate(${pad / 4} ${height + pad / 2})` }, overlay);
  el("rect", { class: "backdrop", x: -size / 3, y: -1.6 * size, width: metres + size * 2 / 3,
               height: 2.1 * size }, bar);
  el("rect", { class: "bar", x: 0, y: 0, width: metres, height: size / 4 }, bar);
  el("text", { x: metres / 2, y: -size / 3, "font-size": size, "text-anchor": "middle" }, bar)
    .textContent = `${metres} m`;
  const arrow = el("g", { id: "north-arrow", transform: `translate(${width - pad / 2} ${pad / 2})` }, overlay);
  el("rect", { class: "backdrop", x: -size, y: -0.5 * size, width: 2 * size, height: 4.2 * size }, arrow);
  el("path", { d: `M 0 ${0.2 * size} L ${0.6 * size} ${2.4 * size} L 0 ${1.9 * size} L ${-0.6 * size} ${2.4 * size} Z` }, arrow);
  el("text", { x: 0, y: 3.5 * size, "font-size": size, "text-anchor": "middle" }, arrow).textContent = "N";
}

// Alerts (lost UAV, low battery, dropped packets, re-allocation) with their mission time;
// `show` takes the whole list [{key, t, kind, text}] and redraws only when it changed.
function alertList() {
  const ul = document.getElementById("alerts");
  let drawn = "";
  return function show(alerts) {
    const sorted = [...alerts].sort((a, b) => a.t - b.t);
    const text = JSON.stringify(sorted);
    if (text === drawn) return;
    drawn = text;
    ul.replaceChildren();
    for (const a of sorted) {
      const li = html("li", { class: `alert ${a.kind}`, "data-kind": a.kind, "data-key": a.key }, undefined, ul);
      html("time", {}, clockText(a.t), li);
      li.append(a.text);
    }
  };
}

function lowBatteryText(id, battery, reserve) {
  return `${id} battery ${battery.toFixed(1)} % below its ${reserve.toFixed(0)} % reserve`;
}

// The page's parts shared by replay and live: UAV rows, markers, trails, task list; `paint`
// draws one frame {t, done: Set of task indices, robots: [{east, north, battery, task,
// status, lost, trail: [[east, north], ...]}]} in the order of `ids`.
function buildPage(scene, ids, mode) {
  drawScene(scene);
  document.getElementById("title").textContent =
    `uavmrta supervision: ${scene.name} (${scene.objective || "plan"}), ${mode}`;
  document.body.classList.add(mode);
  const trails = document.getElementById("trails"), uavs = document.getElementById("uavs");
  const tbody = document.querySelector("#uav-table tbody");
  const robots = ids.map((id, n) => {
    const c = PALETTE[n % PALETTE.length];
    const row = html("tr", { "data-robot": id }, undefined, tbody);
    const cells = ["id", "battery", "alt", "speed", "heading", "task", "status"].map(
      (k) => html("td", { class: k }, "", row));
    swatch(c, cells[0]);
    cells[0].append(id);
    return {
      id, row, cells,
      // Hidden until the UAV's first fix: a marker without one would sit at the map's origin.
      trail: el("polyline", { class: "trail unfixed", "data-robot": id, stroke: c, "stroke-width": 0.6 }, trails),
      marker: el("circle", { class: "uav unfixed", "data-robot": id, r: 2.2, fill: c, "stroke-width": 0.4 }, uavs),
    };
  });
  const taskList = document.getElementById("task-list");
  const taskItems = scene.tasks.map((task) =>
    html("li", { class: "pending", "data-task": task.index }, `${task.site} ${task.measurement}`, taskList));
  const siteGroups = Object.fromEntries([...document.querySelectorAll("g.site")].map((g) => [g.dataset.site, g]));
  const tasksOfSite = {};
  for (const task of scene.tasks) (tasksOfSite[task.site] = tasksOfSite[task.site] || []).push(task.index);

  function paint(frame) {
    const done = frame.done, abandoned = frame.abandoned || new Set();
    taskItems.forEach((li, k) => {
      li.className = done.has(k) ? "done" : (abandoned.has(k) ? "abandoned" : "pending");
    });
    document.getElementById("task-count").textContent = `${done.size}/${scene.tasks.length} done`;
    for (const [site, tasks] of Object.entries(tasksOfSite)) {
      siteGroups[site].classList.toggle("done", tasks.every((k) => done.has(k)));
    }
    frame.robots.forEach((f, n) => {
      const r = robots[n];
      if (f.east === undefined) { r.cells[6].textContent = f.status; return; }
      r.marker.classList.remove("unfixed");
      r.trail.classList.remove("unfixed");
      r.marker.setAttribute("cx", f.east.toFixed(2));
      r.marker.setAttribute("cy", f.north.toFixed(2));
      r.trail.setAttribute("points", f.trail.map((p) => `${p[0]},${p[1]}`).join(" "));
      // Landed: the last reading in flight, not the voltage-based one recovering at rest.
      r.cells[1].textContent = `${f.battery.toFixed(1)} %${f.landed ? " (at landing)" : ""}`;
      r.cells[1].classList.toggle("at-rest", Boolean(f.landed));
      r.cells[2].textContent = f.alt === undefined ? "-" : `${f.alt.toFixed(1)} m`;
      r.cells[3].textContent = f.speed === undefined ? "-" : `${f.speed.toFixed(1)} m/s`;
      r.cells[4].textContent = f.heading === undefined || f.heading === null ? "-" : `${Math.round(f.heading) % 360}\u00b0`;
      r.cells[5].textContent = f.task;
      r.cells[6].textContent = f.status;
      r.marker.classList.toggle("lost", f.lost);
      r.row.classList.toggle("lost", f.lost);
    });
    document.getElementById("clock").textContent = clockText(frame.t);
    showAlerts(frame.alerts);
  }
  const showAlerts = alertList();
  return { robots, paint };
}

// Every alert of a replay, with its time: a UAV's first sample below its battery reserve, and
// its end when it ended other than "mission complete" (the page shows those up to its clock).
function replayAlerts(scene, replay) {
  const reserveOf = Object.fromEntries(scene.robots.map((r) => [r.id, r.reserve_percent]));
  const alerts = [];
  for (const track of replay.robots) {
    const reserve = reserveOf[track.id];
    const low = reserve === undefined || reserve === null ? -1 : track.battery.findIndex((b) => b < reserve);
    if (low >= 0) {
      alerts.push({ key: `battery:${track.id}`, t: track.t[low], kind: "battery",
                    text: lowBatteryText(track.id, track.battery[low], reserve) });
    }
    if (track.status !== "mission complete" && track.t.length) {
      alerts.push({ key: `lost:${track.id}`, t: track.t[track.t.length - 1], kind: "lost",
                    text: `${track.id} lost (${track.status})` });
    }
  }
  for (const [n, r] of (replay.reallocations || []).entries()) {
    alerts.push({ key: `reallocation:${n}`, t: r.t, kind: "reallocation", text: r.text });
  }
  const names = Object.fromEntries(scene.tasks.map((task) => [task.index, `${task.site} ${task.measurement}`]));
  const byReturn = {};
  for (const a of replay.abandoned || []) (byReturn[`${a.robot}@${a.t}`] = byReturn[`${a.robot}@${a.t}`] || { ...a, tasks: [] }).tasks.push(a.task);
  for (const [key, a] of Object.entries(byReturn)) {
    alerts.push({ key: `return:${key}`, t: a.t, kind: "return", text: returnText(a.robot, a.tasks, names) });
  }
  return alerts;
}

// A commanded return to launch: the UAV's tasks it drops are reported, not re-allocated.
function returnText(robot, tasks, names) {
  const list = tasks.map((k) => names[k]).join(", ");
  return `${robot} returning to launch (commanded): ${tasks.length} task${tasks.length === 1 ? "" : "s"} abandoned, not re-allocated${list ? `: ${list}` : ""}`;
}

function setupReplay(scene, replay) {
  const ui = buildPage(scene, replay.robots.map((r) => r.id), "replay");
  const stopsOf = Object.fromEntries(scene.robots.map((r) => [r.id, r.stops]));
  const alerts = replayAlerts(scene, replay);
  const state = { t: 0, playing: false, speed: 10, duration: replay.duration_s, frames: 0 };
  const seek = document.getElementById("seek"), play = document.getElementById("play");

  function render() {
    const t = state.t;
    const done = new Set(replay.inspections.filter((e) => e.t <= t).map((e) => e.task));
    const robots = replay.robots.map((track) => {
      const p = positionAt(track, t);
      const trail = [];
      for (let i = 0; i <= p.i; i++) trail.push([track.east[i], track.north[i]]);
      trail.push([p.east, p.north]);
      const ended = t >= track.t[track.t.length - 1];
      const lost = ended && track.status !== "mission complete";
      const next = (stopsOf[track.id] || []).find((s) => s.tasks.some((k) => !done.has(k)));
      const at = (key) => (track[key] ? track[key][p.i] : undefined);
      const landed = track.landed_t !== null && track.landed_t !== undefined && t >= track.landed_t;
      return {
        east: p.east, north: p.north, battery: p.battery, trail, lost, landed,
        alt: at("height"), speed: at("speed"), heading: at("heading"),
        task: next ? `${next.site}: ${next.measurements.join(", ")}` : (ended ? "-" : "return to depot"),
        status: lost ? `lost (${track.status})` : (ended ? track.status : (t > 0 ? "flying" : "on the pad")),
      };
    });
    const abandoned = new Set((replay.abandoned || []).filter((a) => a.t <= t).map((a) => a.task));
    ui.paint({ t, done, abandoned, robots, alerts: alerts.filter((a) => a.t <= t) });
    seek.value = String(Math.round(1000 * t / Math.max(state.duration, 1e-9)));
    state.frames++;
  }

  let last = null;
  function tick(now) {
    if (state.playing) {
      if (last !== null) state.t = Math.min(state.duration, state.t + (now - last) / 1000 * state.speed);
      last = now;
      if (state.t >= state.duration) { state.playing = false; play.textContent = "Play"; }
      render();
    } else {
      last = null;
    }
    requestAnimationFrame(tick);
  }
  play.addEventListener("click", () => {
    if (state.t >= state.duration) state.t = 0;
    state.playing = !state.playing;
    play.textContent = state.playing ? "Pause" : "Play";
  });
  document.getElementById("speed").addEventListener("change", (e) => { state.speed = Number(e.target.value); });
  seek.addEventListener("input", () => { state.t = state.duration * Number(seek.value) / 1000; render(); });
  render();
  requestAnimationFrame(tick);
  window.uavmrta = { scene, replay, state, render, ready: true };
}

// Live: the server pushes the fleet's state (/api/events); one `snapshot` with the trails so
// far, then an `update` ten times a second whose positions extend the trails.
function setupLive(scene, events) {
  const measurementOf = Object.fromEntries(scene.tasks.map((task) => [task.index, task.measurement]));
  const names = Object.fromEntries(scene.tasks.map((task) => [task.index, `${task.site} ${task.measurement}`]));
  const state = { t: 0, frames: 0, events: 0, live: null, errors: 0, lastPacketMs: null };
  const reserveOf = Object.fromEntries(scene.robots.map((r) => [r.id, r.reserve_percent]));
  const alerts = new Map();  // key -> {key, t, kind, text}: raised once, kept
  const lostNow = {}, episodes = {};  // per UAV: lost now, times it turned lost
  let ui = null, trails = null;

  function raise(key, t, kind, text) {
    const old = alerts.get(key);
    alerts.set(key, { key, t: old ? old.t : t, kind, text });
  }

  // Alerts of one update: a UAV turning lost (again after being heard), below its reserve,
  // datagrams dropped (by reason, counted), and each re-allocation the live document lists.
  function takeAlerts(live) {
    live.robots.forEach((r) => {
      const lost = r.status === "lost";
      if (lost && !lostNow[r.id]) episodes[r.id] = (episodes[r.id] || 0) + 1;
      lostNow[r.id] = lost;
      if (lost) raise(`lost:${r.id}:${episodes[r.id]}`, live.t, "lost", `${r.id} lost (silent ${r.silent_s.toFixed(1)} s)`);
      const reserve = reserveOf[r.id];
      if (r.battery !== undefined && reserve !== undefined && reserve !== null && r.battery < reserve) {
        raise(`battery:${r.id}`, live.t, "battery", lowBatteryText(r.id, r.battery, reserve));
      }
      if (r.mode === "return") {
        raise(`return:${r.id}`, live.t, "return", returnText(r.id, r.abandoned || [], names));
      }
    });
    for (const reason of DROP_REASONS) {
      const n = live.counts[reason] || 0;
      if (n > 0) raise(`dropped:${reason}`, live.t, "dropped", `${n} ${reason} packet${n === 1 ? "" : "s"} dropped`);
    }
    for (const [n, r] of (live.reallocations || []).entries()) {
      raise(`reallocation:${n}`, r.t, "reallocation", r.text);
    }
  }

  // The banner: the page's server gone (the stream broke: the fleet ended or crashed), or no
  // packet from any UAV for the fleet's timeout; either way, how long since the last packet.
  function showBanner() {
    const banner = document.getElementById("banner");
    const live = state.live;
    const since = state.lastPacketMs === null ? null : (Date.now() - state.lastPacketMs) / 1000;
    const ago = since === null ? "no packet heard" : `last packet ${since.toFixed(1)} s ago`;
    let text = null;
    if (window.uavmrta.source.readyState !== EventSource.OPEN) {
      text = `disconnected from the supervision server: ${ago}`;
    } else if (live && since !== null && since > live.timeout_s) {
      text = `disconnected: no packet from any UAV, ${ago}`;
    }
    banner.hidden = text === null;
    banner.textContent = text || "";
    document.body.classList.toggle("disconnected", text !== null);
  }

  function taskText(r) {
    if (r.state === "done") return "-";
    if (r.mode === "hold") return "holding (paused)";
    if (r.site === null || r.site === undefined) return r.state === "takeoff" ? "take-off" : "return to depot";
    const what = (r.tasks || []).map((k) => measurementOf[k]).join(", ");
    return `${r.state === "wait" ? "waiting for " : ""}${r.site}: ${what}`;
  }

  function render() {
    const live = state.live;
    const done = new Set(live.inspections.map((e) => e.task));
    const robots = live.robots.map((r, n) => {
      if (r.east === undefined) return { status: r.status };
      const trail = trails[n];
      const tail = trail[trail.length - 1];
      if (!tail || tail[0] !== r.east || tail[1] !== r.north) trail.push([r.east, r.north]);
      const lost = r.status === "lost";
      return {
        east: r.east, north: r.north, battery: r.battery, trail, lost, task: taskText(r), landed: r.landed,
        alt: r.up, speed: r.speed, heading: r.heading,
        status: lost ? `lost (silent ${r.silent_s.toFixed(1)} s)` : r.status,
      };
    });
    takeAlerts(live);
    const abandoned = new Set(live.robots.flatMap((r) => r.abandoned || []));
    ui.paint({ t: live.t, done, abandoned, robots, alerts: [...alerts.values()] });
    const c = live.counts;
    const dropped = DROP_REASONS.map((k) => `${k} ${c[k] || 0}`);
    document.getElementById("packets").textContent = `accepted ${c.accepted || 0}; dropped: ${dropped.join(", ")}`;
    const hint = document.getElementById("packets-hint");
    hint.textContent = live.hint || "";
    hint.hidden = !live.hint;
    state.t = live.t;
    state.frames++;
  }

  function take(kind, message) {
    const live = JSON.parse(message.data);
    if (ui === null) ui = buildPage(scene, live.robots.map((r) => r.id), "live");
    if (kind === "snapshot" || trails === null) {
      trails = live.robots.map((r) => (r.trail || []).map((p) => [p[1], p[2]]));
    }
    state.live = live;
    state.events++;
    const heard = live.robots.filter((r) => r.silent_s !== undefined).map((r) => r.silent_s);
    if (heard.length) state.lastPacketMs = Date.now() - 1000 * Math.min(...heard);
    render();
    window.uavmrta.ready = true;
  }
  window.uavmrta = { scene, state, ready: false };
  const source = new EventSource(events);
  source.addEventListener("snapshot", (m) => take("snapshot", m));
  source.addEventListener("update", (m) => take("update", m));
  source.onerror = () => { state.errors++; showBanner(); };
  window.uavmrta.source = source;
  setInterval(showBanner, 250);
}

function fetchJSON(path) {
  return fetch(path).then((r) => { if (!r.ok) throw new Error(`${path}: ${r.statusText}`); return r.json(); });
}

fetch("/api/session")
  .then((r) => (r.ok ? r.json() : { mode: "replay" }))
  .then((session) => {
    if (session.mode === "live") {
      return fetchJSON("/api/scene").then((scene) => setupLive(scene, "/api/events"));
    }
    return Promise.all([fetchJSON("/api/scene"), fetchJSON("/api/replay")])
      .then(([scene, replay]) => setupReplay(scene, replay));
  })
  .catch((err) => { document.getElementById("title").textContent = `uavmrta supervision: ${err}`; });
