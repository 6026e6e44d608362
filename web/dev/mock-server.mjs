#!/usr/bin/env node
// Mock mothership for developing the dashboard without the Rust server.
// Node 20, no npm packages: static files + REST routes on node:http, RFC 6455 WebSocket by hand.
//
//   node web/dev/mock-server.mjs --port 8090 --robots 50 [--speed 10] [--demo] [--token dev-token]
//
// --speed multiplies simulated time (the e2e test uses it to finish a mission quickly),
// --demo dispatches a mission over all robots at start (for screenshots at 50 robots).
// POST /dev/drop-ws?secs=5 closes every WebSocket and refuses new ones for that long (banner test).
import http from 'node:http';
import fs from 'node:fs';
import path from 'node:path';
import crypto from 'node:crypto';
import { fileURLToPath } from 'node:url';

const args = Object.fromEntries(
  process.argv.slice(2).reduce((acc, a, i, all) => {
    if (a.startsWith('--')) acc.push([a.slice(2), all[i + 1] && !all[i + 1].startsWith('--') ? all[i + 1] : 'true']);
    return acc;
  }, []),
);
const PORT = Number(args.port ?? 8090);
const N_ROBOTS = Math.max(1, Math.min(200, Number(args.robots ?? 3)));
const SPEED = Number(args.speed ?? 1);
const TOKEN = args.token ?? 'dev-token';
const WEB_DIR = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..');
const DT = 0.05; // simulation step [s]
const MOTHERSHIP = [0, 0];

// ---------------------------------------------------------------- robots
const robots = [];
for (let i = 0; i < N_ROBOTS; i++) {
  const col = i % 10, row = Math.floor(i / 10);
  robots.push({
    robot_id: `r${i + 1}`, worker_id: `w${i + 1}`, health: 'up', mode: 'idle',
    x: MOTHERSHIP[0] - 10 - row * 8, y: MOTHERSHIP[1] - 20 + col * 4.5, theta: 0,
    v_x: 0, v_y: 0, omega: 0, v_ref: 0, omega_ref: 0, l_d: 1.5, lookahead: [0, 0],
    u_left: 0, u_right: 0, trash_on_board_kg: 0, capacity_kg: 500, run_id: null,
    waypoint_index: 0, waypoint_count: 0, sim_time_s: 0, publish_unix_ns: 0, receive_unix_ns: 0,
    // private
    _v: 0, _queue: [], _run: null, _unload: 0, _paused: false, _home: null,
  });
}
for (const r of robots) r._home = [r.x, r.y];
let simTime = 0;
let nextRunId = 1;
const missions = [];

// ---------------------------------------------------------------- planner (boustrophedon, crude)
function polyArea(p) {
  let a = 0;
  for (let i = 0; i < p.length; i++) { const [x1, y1] = p[i], [x2, y2] = p[(i + 1) % p.length]; a += x1 * y2 - x2 * y1; }
  return Math.abs(a) / 2;
}
function pointInRing(x, y, ring) {
  let inside = false;
  for (let i = 0, j = ring.length - 1; i < ring.length; j = i++) {
    const [xi, yi] = ring[i], [xj, yj] = ring[j];
    if ((yi > y) !== (yj > y) && x < ((xj - xi) * (y - yi)) / (yj - yi) + xi) inside = !inside;
  }
  return inside;
}
function scanline(ring, y) {
  const xs = [];
  for (let i = 0, j = ring.length - 1; i < ring.length; j = i++) {
    const [xi, yi] = ring[i], [xj, yj] = ring[j];
    if ((yi > y) !== (yj > y)) xs.push(((xj - xi) * (y - yi)) / (yj - yi) + xi);
  }
  return xs.sort((a, b) => a - b);
}
function geojsonToLocal(fc) {
  const pt = fc.features.find((f) => f.geometry?.type === 'Point');
  const [lon0, lat0] = pt ? pt.geometry.coordinates : fc.features[0].geometry.coordinates[0][0];
  const R = 6378137, k = Math.PI / 180;
  const proj = ([lon, lat]) => [(lon - lon0) * k * R * Math.cos(lat0 * k), (lat - lat0) * k * R];
  const regions = [];
  for (const f of fc.features) {
    const g = f.geometry;
    const polys = g.type === 'Polygon' ? [g.coordinates] : g.type === 'MultiPolygon' ? g.coordinates : [];
    for (const p of polys) regions.push({ polygon: p[0].map(proj), holes: p.slice(1).map((h) => h.map(proj)), density_kg_per_m2: f.properties?.density_kg_per_m2 ?? 0 });
  }
  return { frame: 'local', mothership: [0, 0], regions };
}
function plan(body) {
  let map = body.map;
  if (!map || typeof map !== 'object') throw httpError(400, 'bad_request', 'missing "map"');
  if (map.type === 'FeatureCollection') map = geojsonToLocal(map);
  if (!Array.isArray(map.regions) || map.regions.length === 0) throw httpError(422, 'invalid_map', 'the map has no regions');
  for (const [i, r] of map.regions.entries()) {
    if (!Array.isArray(r.polygon) || r.polygon.length < 3) throw httpError(422, 'invalid_map', `region ${i}: a polygon needs at least 3 vertices`);
    if (!(r.density_kg_per_m2 >= 0)) throw httpError(422, 'invalid_map', `region ${i}: density must be ≥ 0`);
  }
  // as the real API: "fleet" is an array of robot ids or RobotSpecs, default every robot
  if (body.fleet !== undefined && !Array.isArray(body.fleet)) throw httpError(422, 'invalid_body', 'fleet: expected an array of robot ids or specs');
  if (Array.isArray(body.fleet) && body.fleet.length === 0) throw httpError(422, 'invalid_body', 'fleet: empty; omit it to use every robot');
  const fleet = (body.fleet ?? robots.map((r) => r.robot_id)).map((f) => (typeof f === 'string' ? { id: f } : f));
  fleet.forEach((f, i) => { if (!robots.some((r) => r.robot_id === f.id)) throw httpError(422, 'invalid_body', `fleet[${i}]: not one of the mothership's robots`); });
  const specs = fleet.map((f) => ({ id: f.id, capacity_kg: f.capacity_kg ?? 500, intake_width_m: f.intake_width_m ?? 2, v_d: f.v_d ?? 2 }));
  if (specs.length === 0) throw httpError(422, 'no_robots', 'no robot is available');
  const w = specs[0].intake_width_m;
  // lanes over all regions, east-west, boustrophedon
  const lanes = [];
  let area = 0, trash = 0;
  map.regions.forEach((r, ri) => {
    const a = polyArea(r.polygon) - (r.holes ?? []).reduce((s, h) => s + polyArea(h), 0);
    area += a; trash += a * r.density_kg_per_m2;
    const ys = r.polygon.map((p) => p[1]);
    const y0 = Math.min(...ys), y1 = Math.max(...ys);
    let flip = false;
    for (let y = y0 + w / 2; y < y1; y += w) {
      const xs = scanline(r.polygon, y);
      for (let k = 0; k + 1 < xs.length; k += 2) {
        const seg = flip ? [[xs[k + 1], y], [xs[k], y]] : [[xs[k], y], [xs[k + 1], y]];
        const len = Math.abs(xs[k + 1] - xs[k]);
        if (len > 0.5) lanes.push({ seg, kg: len * w * r.density_kg_per_m2, region: ri });
      }
      flip = !flip;
    }
  });
  // contiguous chunks per robot, then runs by capacity
  const per = Math.ceil(lanes.length / specs.length);
  const ms = map.mothership;
  const d = (a, b) => Math.hypot(a[0] - b[0], a[1] - b[1]);
  const robotPlans = specs.map((s, i) => {
    const mine = lanes.slice(i * per, (i + 1) * per);
    const runs = [];
    let cur = null, t = 0;
    const close = () => {
      if (!cur) return;
      cur.sweep_end = cur.waypoints.length - 1;
      cur.waypoints.push([...ms]);
      let L = 0;
      for (let k = 1; k < cur.waypoints.length; k++) L += d(cur.waypoints[k - 1], cur.waypoints[k]);
      cur.length_m = L; cur.est_time_s = L / s.v_d + 2 * cur.lane_count + 20; cur.start_s = t; t += cur.est_time_s;
      cur.regions = [...new Set(cur.regions)].sort();
      runs.push(cur); cur = null;
    };
    for (const l of mine) {
      if (cur && cur.trash_kg + l.kg > s.capacity_kg) close();
      if (!cur) cur = { robot_id: s.id, regions: [], waypoints: [[...ms]], sweep_start: 1, sweep_end: 1, lanes: [], lane_count: 0, trash_kg: 0, length_m: 0, est_time_s: 0, start_s: 0 };
      cur.lanes.push(cur.waypoints.length);
      cur.waypoints.push(l.seg[0], l.seg[1]);
      cur.lane_count++; cur.trash_kg += l.kg; cur.regions.push(l.region);
    }
    close();
    return { robot_id: s.id, runs, length_m: runs.reduce((a, r) => a + r.length_m, 0), time_s: t };
  });
  const allRuns = robotPlans.flatMap((r) => r.runs);
  return {
    map,
    plan: {
      robots: robotPlans,
      totals: {
        area_m2: area, trash_kg: trash, planned_trash_kg: allRuns.reduce((a, r) => a + r.trash_kg, 0),
        covered_fraction: lanes.length ? Math.min(1, (lanes.reduce((a, l) => a + Math.abs(l.seg[1][0] - l.seg[0][0]), 0) * w) / area) : 0,
        run_count: allRuns.length, lane_count: lanes.length,
        total_length_m: allRuns.reduce((a, r) => a + r.length_m, 0),
        makespan_s: Math.max(0, ...robotPlans.map((r) => r.time_s)),
      },
    },
  };
}

// ---------------------------------------------------------------- trash grid
const CELL = 2;
function makeGrid(map) {
  const pts = map.regions.flatMap((r) => r.polygon);
  const xs = pts.map((p) => p[0]), ys = pts.map((p) => p[1]);
  const x0 = Math.floor(Math.min(...xs) / CELL) * CELL, y0 = Math.floor(Math.min(...ys) / CELL) * CELL;
  const cols = Math.ceil((Math.max(...xs) - x0) / CELL), rows = Math.ceil((Math.max(...ys) - y0) / CELL);
  const kg = new Float64Array(cols * rows);
  for (let j = 0; j < rows; j++) for (let i = 0; i < cols; i++) {
    const cx = x0 + (i + 0.5) * CELL, cy = y0 + (j + 0.5) * CELL;
    for (const r of map.regions) {
      if (pointInRing(cx, cy, r.polygon) && !(r.holes ?? []).some((h) => pointInRing(cx, cy, h))) { kg[j * cols + i] = r.density_kg_per_m2 * CELL * CELL; break; }
    }
  }
  return { x0, y0, cols, rows, kg, initial: kg.reduce((a, b) => a + b, 0), cellsWithTrash: kg.reduce((a, b) => a + (b > 0), 0) };
}

// ---------------------------------------------------------------- missions
function createMission(body) {
  const { map, plan: p } = plan(body);
  const m = {
    id: missions.length + 1, status: 'queued', fleet: p.robots.map((r) => r.robot_id), created_unix_ms: Date.now(), started_sim_s: simTime, finished_sim_s: null,
    map, plan: p, grid: makeGrid(map), tracks: new Map(), runs: [],
  };
  for (const rp of p.robots) {
    const r = robots.find((x) => x.robot_id === rp.robot_id);
    for (const [index, run] of rp.runs.entries()) {
      const rs = { id: nextRunId++, planned_robot: rp.robot_id, robot_id: null, index, parent_run: null, status: 'queued', waypoint_count: run.waypoints.length, last_waypoint: 0, trash_kg: 0, run };
      m.runs.push(rs);
      if (r) r._queue.push({ mission: m, rs });
    }
  }
  missions.push(m);
  if (!m.runs.length) m.status = 'done';
  return m;
}
function missionView(m, full = true) {
  const collected = m.runs.reduce((a, r) => a + r.trash_kg, 0);
  const cleared = m.grid.kg.reduce((a, kg, i) => a + (kg < 1e-9 ? 1 : 0), 0) - (m.grid.cols * m.grid.rows - m.grid.cellsWithTrash);
  const covered = m.grid.cellsWithTrash ? cleared / m.grid.cellsWithTrash : 0;
  // MissionSummary / MissionDetail of the real API (server/src/mission.rs)
  const v = {
    id: m.id, created_unix_ms: m.created_unix_ms, status: m.status, fleet: m.fleet,
    run_count: m.runs.length, runs_finished: m.runs.filter((r) => r.status === 'finished').length,
    trash_collected_kg: collected, planned_trash_kg: m.plan.totals.planned_trash_kg, covered_fraction: covered,
  };
  if (full) {
    v.runs = m.runs.map(({ run, ...rest }) => rest);
    const g = m.grid;
    v.trash = { cell_m: CELL, nx: g.cols, ny: g.rows, initial_kg: g.initial, remaining_kg: g.kg.reduce((a, b) => a + b, 0), trash_cells: g.cellsWithTrash, swept_cells: Math.max(0, cleared) };
    v.plan = m.plan;
  }
  return v;
}
function finishCheck(m) {
  if (m.status === 'running' && m.runs.every((r) => r.status === 'finished' || r.status === 'lost' || r.status === 'cancelled')) {
    m.status = 'done'; m.finished_sim_s = simTime;
    emit({ kind: 'mission_status', mission_id: m.id, status: 'done' }, 'mission');
  }
}

// ---------------------------------------------------------------- simulation
function startNext(r) {
  const job = r._queue.shift();
  if (!job) { r.mode = 'idle'; r.run_id = null; r.waypoint_count = 0; r._run = null; return; }
  const { mission, rs } = job;
  if (mission.status === 'done' || mission.status === 'cancelled') return startNext(r);
  if (mission.status === 'queued') { mission.status = 'running'; emit({ kind: 'mission_status', mission_id: mission.id, status: 'running' }, 'mission'); }
  rs.status = 'active'; rs.robot_id = r.robot_id;
  emit({ kind: 'run_status', mission_id: mission.id, run_id: rs.id, robot_id: r.robot_id, status: 'active' }, 'mission');
  r._run = { mission, rs, wps: rs.run.waypoints, sweepStart: rs.run.sweep_start, sweepEnd: rs.run.sweep_end, lanes: new Set(rs.run.lanes) };
  r.run_id = rs.id; r.waypoint_index = 1; r.waypoint_count = rs.run.waypoints.length; r.mode = 'transiting';
  emit({ kind: 'run_started', robot_id: r.robot_id, run_id: rs.id });
}
function wrap(a) { while (a > Math.PI) a -= 2 * Math.PI; while (a < -Math.PI) a += 2 * Math.PI; return a; }
function steerTo(r, tx, ty, vmax, dt) {
  const dx = tx - r.x, dy = ty - r.y, dist = Math.hypot(dx, dy);
  const alpha = wrap(Math.atan2(dy, dx) - r.theta);
  r.l_d = Math.max(1.5, Math.min(8, 1.5 + 2.5 * r._v));
  r.v_ref = Math.min(vmax, dist) * Math.max(0.2, Math.cos(alpha));
  r.omega_ref = Math.max(-0.6, Math.min(0.6, (2 * Math.max(r._v, 0.3) * Math.sin(alpha)) / r.l_d));
  return dist;
}
function lookaheadPoint(r, wps, idx) {
  // first point on the path beyond l_d from the robot, starting at the target segment
  let [px, py] = [r.x, r.y];
  for (let k = idx; k < wps.length; k++) {
    const [qx, qy] = wps[k];
    const dq = Math.hypot(qx - r.x, qy - r.y);
    if (dq >= r.l_d) {
      const [ax, ay] = k === idx ? [r.x, r.y] : wps[k - 1];
      // along segment a→q find point at distance l_d from robot (coarse bisection)
      let lo = 0, hi = 1;
      for (let it = 0; it < 12; it++) { const m = (lo + hi) / 2; const x = ax + (qx - ax) * m, y = ay + (qy - ay) * m; if (Math.hypot(x - r.x, y - r.y) < r.l_d) lo = m; else hi = m; }
      return [ax + (qx - ax) * hi, ay + (qy - ay) * hi];
    }
    [px, py] = [qx, qy];
  }
  return [px, py];
}
function step(dt) {
  simTime += dt;
  for (const r of robots) {
    r.sim_time_s = simTime;
    if (r.health === 'lost') continue;
    if (r.mode === 'idle' && !r._run) startNext(r);
    if (r._paused) { r.v_ref = 0; r.omega_ref = 0; }
    else if (r.mode === 'unloading') {
      r.v_ref = 0; r.omega_ref = 0; r._unload -= dt;
      if (r._unload <= 0) {
        const { mission, rs } = r._run; rs.status = 'finished';
        emit({ kind: 'run_status', mission_id: mission.id, run_id: rs.id, robot_id: r.robot_id, status: 'finished' }, 'mission');
        emit({ kind: 'run_finished', robot_id: r.robot_id, run_id: rs.id, trash_kg: r.trash_on_board_kg });
        r.trash_on_board_kg = 0; r._run = null; r.mode = 'idle'; finishCheck(mission); startNext(r);
      }
    } else if (r._run) {
      const run = r._run, wps = run.wps;
      const target = r.mode === 'returning' && r._returnHome ? wps.length - 1 : r.waypoint_index;
      const [tx, ty] = wps[target];
      r.lookahead = lookaheadPoint(r, wps, target);
      const dist = steerTo(r, r.lookahead[0], r.lookahead[1], 2.0, dt);
      // reached: close to it, or past the line through it perpendicular to the segment
      const [fx, fy] = wps[Math.max(0, target - 1)];
      const passed = (tx - fx) * (r.x - tx) + (ty - fy) * (r.y - ty) > 0;
      if (Math.hypot(tx - r.x, ty - r.y) < 1.5 || (passed && Math.hypot(tx - r.x, ty - r.y) < 6)) {
        emit({ kind: 'waypoint_reached', robot_id: r.robot_id, run_id: run.rs.id, waypoint: target });
        if (target >= wps.length - 1) { r.mode = 'unloading'; r._unload = 8; r._returnHome = false; }
        else {
          r.waypoint_index = target + 1; run.rs.last_waypoint = target;
          r.mode = r.waypoint_index <= run.sweepStart ? 'transiting' : r.waypoint_index <= run.sweepEnd ? 'sweeping' : 'returning';
        }
      }
      void dist;
    } else {
      // idle: drift to the parking slot
      const [hx, hy] = r._home;
      if (Math.hypot(hx - r.x, hy - r.y) > 1.5) { r.lookahead = [hx, hy]; steerTo(r, hx, hy, 1.0, dt); } else { r.v_ref = 0; r.omega_ref = 0; r.lookahead = [r.x, r.y]; }
    }
    // first-order dynamics
    r._v += (r.v_ref - r._v) * Math.min(1, dt / 1.2);
    r.omega += (r.omega_ref - r.omega) * Math.min(1, dt / 0.6);
    r.theta = wrap(r.theta + r.omega * dt);
    r.x += r._v * Math.cos(r.theta) * dt; r.y += r._v * Math.sin(r.theta) * dt;
    r.v_x = r._v * Math.cos(r.theta); r.v_y = r._v * Math.sin(r.theta);
    const base = (r.v_ref / 2) * 60 + (r._v < r.v_ref ? 15 : 0);
    r.u_left = Math.max(-100, Math.min(100, base - r.omega_ref * 60));
    r.u_right = Math.max(-100, Math.min(100, base + r.omega_ref * 60));
    // trash collection while sweeping
    if (r._run && r.mode === 'sweeping' && r._v > 0.2) {
      const g = r._run.mission.grid;
      // the intake is 2 m wide: the cells under its two ends and its centre
      const nx = -Math.sin(r.theta) * 0.95, ny = Math.cos(r.theta) * 0.95;
      const cells = new Set();
      for (const f of [-1, 0, 1]) {
        const i = Math.floor((r.x + f * nx - g.x0) / CELL), j = Math.floor((r.y + f * ny - g.y0) / CELL);
        if (i >= 0 && j >= 0 && i < g.cols && j < g.rows) cells.add(j * g.cols + i);
      }
      for (const k of cells) {
        const take = Math.min(g.kg[k], r.capacity_kg - r.trash_on_board_kg);
        g.kg[k] -= take; r.trash_on_board_kg += take; r._run.rs.trash_kg += take;
        if (r.trash_on_board_kg >= r.capacity_kg - 1e-6 && !r._returnHome) {
          r._returnHome = true; r.mode = 'returning';
          emit({ kind: 'hopper_full', robot_id: r.robot_id, run_id: r.run_id, trash_kg: r.trash_on_board_kg });
        }
      }
    }
    if (r._run && Math.round(simTime / dt) % 10 === 0) {
      const m = r._run.mission;
      if (!m.tracks.has(r.robot_id)) m.tracks.set(r.robot_id, []);
      // virtual unix time: the mock's clock runs --speed times faster than the wall
      m.tracks.get(r.robot_id).push({ robot_id: r.robot_id, mission_id: m.id, t_unix_ms: Math.round(m.created_unix_ms + 1000 * (simTime - m.started_sim_s)), x: +r.x.toFixed(2), y: +r.y.toFixed(2), theta: +r.theta.toFixed(3), mode: r.mode });
    }
  }
}
let lastWall = performance.now();
setInterval(() => {
  const now = performance.now();
  let simDt = Math.min(1, (now - lastWall) / 1000) * SPEED;
  lastWall = now;
  while (simDt > 1e-9) { const d = Math.min(DT, simDt); step(d); simDt -= d; }
  const ns = BigInt(Date.now()) * 1000000n;
  for (const r of robots) { r.publish_unix_ns = Number(ns - 3000000n); r.receive_unix_ns = Number(ns); }
}, 1000 * DT);

function publicRobot(r) {
  const o = {};
  for (const k in r) if (k[0] !== '_') o[k] = r[k];
  return o;
}

// ---------------------------------------------------------------- WebSocket (RFC 6455, server side)
const clients = new Set();
let wsRefuseUntil = 0;
function wsFrame(text) {
  const payload = Buffer.from(text);
  const n = payload.length;
  const head = n < 126 ? Buffer.from([0x81, n]) : n < 65536 ? Buffer.from([0x81, 126, n >> 8, n & 255]) : Buffer.concat([Buffer.from([0x81, 127]), (() => { const b = Buffer.alloc(8); b.writeBigUInt64BE(BigInt(n)); return b; })()]);
  return Buffer.concat([head, payload]);
}
function wsUpgrade(req, socket) {
  const key = req.headers['sec-websocket-key'];
  if (!key || Date.now() < wsRefuseUntil) { socket.end('HTTP/1.1 503 Service Unavailable\r\n\r\n'); return; }
  const accept = crypto.createHash('sha1').update(key + '258EAFA5-E914-47DA-95CA-C5AB0DC85B11').digest('base64');
  socket.write(`HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Accept: ${accept}\r\n\r\n`);
  const url = new URL(req.url, 'http://x');
  const hz = Math.max(1, Math.min(100, Number(url.searchParams.get('hz') ?? 20)));
  const only = url.searchParams.get('robots')?.split(',').filter(Boolean);
  const c = { socket, only, seq: 0 };
  clients.add(c);
  const timer = setInterval(() => {
    const list = only ? robots.filter((r) => only.includes(r.robot_id)) : robots;
    send(c, { type: 'state', t: Date.now() / 1000, seq: ++c.seq, robots: list.map(publicRobot) });
  }, 1000 / hz);
  let buf = Buffer.alloc(0);
  socket.on('data', (d) => {
    buf = Buffer.concat([buf, d]);
    while (buf.length >= 2) {
      const op = buf[0] & 15; let len = buf[1] & 127, off = 2;
      if (len === 126) { if (buf.length < 4) return; len = buf.readUInt16BE(2); off = 4; } else if (len === 127) { if (buf.length < 10) return; len = Number(buf.readBigUInt64BE(2)); off = 10; }
      const masked = buf[1] & 128; const mask = masked ? buf.subarray(off, off + 4) : null; if (masked) off += 4;
      if (buf.length < off + len) return;
      const data = Buffer.from(buf.subarray(off, off + len)); if (mask) for (let i = 0; i < data.length; i++) data[i] ^= mask[i & 3];
      buf = buf.subarray(off + len);
      if (op === 8) { socket.end(Buffer.from([0x88, 0])); }
      else if (op === 9) socket.write(Buffer.concat([Buffer.from([0x8a, data.length]), data]));
    }
  });
  const bye = () => { clearInterval(timer); clients.delete(c); };
  socket.on('close', bye); socket.on('error', bye);
}
function send(c, obj) { if (!c.socket.destroyed) c.socket.write(wsFrame(JSON.stringify(obj))); }
function emit(event, source = 'robot') {
  const rid = source === 'robot' ? event.robot_id : null;
  for (const c of clients) if (!rid || !c.only || c.only.includes(rid)) send(c, { type: 'event', t: Date.now() / 1000, source, event });
}

// ---------------------------------------------------------------- HTTP
function httpError(status, code, message) { const e = new Error(message); e.status = status; e.code = code; return e; }
const MIME = { '.html': 'text/html; charset=utf-8', '.js': 'text/javascript; charset=utf-8', '.mjs': 'text/javascript; charset=utf-8', '.css': 'text/css; charset=utf-8', '.json': 'application/json', '.png': 'image/png', '.svg': 'image/svg+xml' };
function json(res, status, body) { const s = JSON.stringify(body); res.writeHead(status, { 'content-type': 'application/json', 'content-length': Buffer.byteLength(s) }); res.end(s); }
function readBody(req) {
  return new Promise((ok, fail) => { let s = ''; req.on('data', (d) => (s += d)); req.on('end', () => { try { ok(s ? JSON.parse(s) : {}); } catch { fail(httpError(400, 'bad_json', 'the body is not valid JSON')); } }); });
}
function auth(req) { if (req.headers.authorization !== `Bearer ${TOKEN}`) throw httpError(401, 'unauthorized', 'missing or wrong bearer token'); }
function findMission(id) { const m = missions.find((x) => String(x.id) === id); if (!m) throw httpError(404, 'not_found', `no mission ${id}`); return m; }
function findRobot(id) { const r = robots.find((x) => x.robot_id === id); if (!r) throw httpError(404, 'not_found', `no robot ${id}`); return r; }

async function route(req, res) {
  const url = new URL(req.url, 'http://x');
  const p = url.pathname, M = req.method;
  let m;
  if (M === 'GET' && p === '/api/v1/robots') return json(res, 200, robots.map((r) => ({ id: r.robot_id, spec: { id: r.robot_id, capacity_kg: r.capacity_kg, intake_width_m: 2, v_d: 2 }, health: r.health, state: publicRobot(r), assignment: { run_id: r.run_id, mission_id: r._run?.mission.id ?? null } })));
  // /plan changes nothing and is open like the reads (as in the real API)
  if (M === 'POST' && p === '/api/v1/plan') return json(res, 200, plan(await readBody(req)).plan);
  if (M === 'POST' && p === '/api/v1/missions') { auth(req); const mi = createMission(await readBody(req)); return json(res, 201, { id: mi.id, status: mi.status, fleet: mi.fleet, plan: mi.plan }); }
  if (M === 'GET' && p === '/api/v1/missions') return json(res, 200, missions.map((x) => missionView(x, false)));
  if (M === 'GET' && (m = p.match(/^\/api\/v1\/missions\/([^/]+)$/))) return json(res, 200, missionView(findMission(m[1])));
  if (M === 'GET' && (m = p.match(/^\/api\/v1\/missions\/([^/]+)\/trash$/))) {
    const g = findMission(m[1]).grid;
    return json(res, 200, { mission_id: Number(m[1]), origin: [g.x0, g.y0], cell_m: CELL, nx: g.cols, ny: g.rows, initial_kg: g.initial, remaining_kg: g.kg.reduce((a, b) => a + b, 0), trash_cells: g.cellsWithTrash, swept_cells: Math.max(0, g.cellsWithTrash - g.kg.filter((v) => v > 0).length), cells_kg: Array.from(g.kg, (v) => +v.toFixed(3)) });
  }
  if (M === 'GET' && (m = p.match(/^\/api\/v1\/missions\/([^/]+)\/tracks$/))) {
    const mi = findMission(m[1]);
    return json(res, 200, { mission_id: mi.id, tracks: [...mi.tracks.values()].flat().sort((a, b) => a.t_unix_ms - b.t_unix_ms) });
  }
  if (M === 'POST' && (m = p.match(/^\/api\/v1\/missions\/([^/]+)\/cancel$/))) {
    auth(req); const mi = findMission(m[1]);
    if (mi.status !== 'running' && mi.status !== 'queued') throw httpError(409, 'conflict', `mission ${mi.id} is ${mi.status}`);
    mi.status = 'cancelled'; mi.finished_sim_s = simTime;
    for (const r of robots) { r._queue = r._queue.filter((j) => j.mission !== mi); if (r._run?.mission === mi) { r._run.rs.status = 'cancelled'; r._returnHome = true; r.mode = 'returning'; emit({ kind: 'aborted', robot_id: r.robot_id, run_id: r.run_id, trash_kg: r.trash_on_board_kg }); } }
    for (const rs of mi.runs) if (rs.status === 'queued') rs.status = 'cancelled';
    return json(res, 200, missionView(mi, false));
  }
  if (M === 'POST' && (m = p.match(/^\/api\/v1\/robots\/([^/]+)\/(pause|resume|return)$/))) {
    auth(req); const r = findRobot(m[1]);
    if (m[2] === 'pause') { r._paused = true; r._prevMode = r.mode; r.mode = 'paused'; emit({ kind: 'paused', robot_id: r.robot_id }); }
    if (m[2] === 'resume') { if (r._paused) { r._paused = false; r.mode = r._prevMode ?? 'idle'; } emit({ kind: 'resumed', robot_id: r.robot_id }); }
    if (m[2] === 'return') { if (r._run) { r._returnHome = true; r.mode = 'returning'; r._paused = false; } }
    return json(res, 202, { robot_id: r.robot_id, command: m[2] });
  }
  if (M === 'POST' && p === '/dev/drop-ws') {
    wsRefuseUntil = Date.now() + 1000 * Number(url.searchParams.get('secs') ?? 5);
    for (const c of clients) c.socket.destroy();
    return json(res, 200, { dropped: true });
  }
  if (M === 'GET' && !p.startsWith('/api/')) {
    const rel = p === '/' ? 'index.html' : p.slice(1);
    const file = path.resolve(WEB_DIR, rel);
    if (!file.startsWith(WEB_DIR) || !fs.existsSync(file) || fs.statSync(file).isDirectory()) throw httpError(404, 'not_found', p);
    res.writeHead(200, { 'content-type': MIME[path.extname(file)] ?? 'application/octet-stream', 'cache-control': 'no-store' });
    return fs.createReadStream(file).pipe(res);
  }
  throw httpError(404, 'not_found', `no route ${M} ${p}`);
}
const server = http.createServer((req, res) => {
  route(req, res).catch((e) => json(res, e.status ?? 500, { error: { code: e.code ?? 'internal', message: e.message } }));
});
server.on('upgrade', (req, socket) => {
  if (new URL(req.url, 'http://x').pathname === '/api/v1/telemetry') wsUpgrade(req, socket);
  else socket.destroy();
});
server.listen(PORT, '127.0.0.1', () => {
  console.log(`mock mothership on http://127.0.0.1:${PORT}/ with ${N_ROBOTS} robots, speed ×${SPEED}, token "${TOKEN}"`);
  if (args.demo) {
    const w = Math.max(60, N_ROBOTS * 6);
    createMission({ map: { frame: 'local', mothership: MOTHERSHIP, regions: [{ polygon: [[20, -w / 2], [20 + w, -w / 2], [20 + w, w / 2], [20, w / 2]], density_kg_per_m2: 0.05 }] } });
  }
});
