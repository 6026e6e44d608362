// The binary telemetry state frame (`/api/v1/telemetry?format=binary`, layout version 1, the
// README's "Telemetry" section and server/src/api/frame.rs): a header, then one column per field,
// read here as typed-array views on the message's ArrayBuffer (no copy, no object per robot).

// code -> [name, bytes per value (0: string), typed-array constructor]
const COLS = new Map([
  [1, ['health', 1, Uint8Array]], [2, ['mode', 1, Uint8Array]],
  [3, ['x', 8, Float64Array]], [4, ['y', 8, Float64Array]],
  [5, ['theta', 4, Float32Array]], [6, ['v_x', 4, Float32Array]], [7, ['v_y', 4, Float32Array]],
  [8, ['omega', 4, Float32Array]], [9, ['v_ref', 4, Float32Array]], [10, ['omega_ref', 4, Float32Array]],
  [11, ['l_d', 4, Float32Array]], [12, ['lookahead_x', 8, Float64Array]], [13, ['lookahead_y', 8, Float64Array]],
  [14, ['u_left', 4, Float32Array]], [15, ['u_right', 4, Float32Array]],
  [16, ['trash_on_board_kg', 4, Float32Array]], [17, ['capacity_kg', 4, Float32Array]],
  [18, ['distance_m', 4, Float32Array]], [19, ['energy_j', 4, Float32Array]],
  [20, ['run_id', 4, Uint32Array]], [21, ['waypoint_index', 4, Uint32Array]], [22, ['waypoint_count', 4, Uint32Array]],
  [23, ['sim_time_s', 8, Float64Array]], [24, ['publish_unix_ns', 8, BigUint64Array]], [25, ['receive_unix_ns', 8, BigUint64Array]],
  [26, ['current_east_mps', 4, Float32Array]], [27, ['current_north_mps', 4, Float32Array]],
  [28, ['drift_x_m', 4, Float32Array]], [29, ['drift_y_m', 4, Float32Array]],
  [30, ['worker_id', 0, null]], [31, ['robot_id', 0, null]],
]);

export const MODES = ['idle', 'transiting', 'sweeping', 'returning', 'unloading', 'paused', 'link_lost', 'waiting'];
export const HEALTHS = ['starting', 'up', 'lost'];

// The fields the dashboard asks for (JSON names; the rest it reads from GET /robots).
export const DASHBOARD_FIELDS = [
  'health', 'mode', 'x', 'y', 'theta', 'v_x', 'v_y', 'omega', 'v_ref', 'omega_ref', 'l_d', 'lookahead', 'u_left', 'u_right',
  'trash_on_board_kg', 'capacity_kg', 'run_id', 'waypoint_index', 'waypoint_count', 'sim_time_s', 'current_estimate', 'drift_m',
];

const utf8 = new TextDecoder();
const pad8 = (n) => (n + 7) & ~7;

// The frame in `buf` (an ArrayBuffer) as {t, seq, n, cols: {name: typed array}, ids: [string]},
// or null when it is not a version-1 frame. Unknown codes are an error (their size is unknown).
export function decodeFrame(buf) {
  if (buf.byteLength < 32) return null;
  const dv = new DataView(buf);
  if (dv.getUint32(0, true) !== 0x53544b53 /* "SKTS" */ || dv.getUint16(4, true) !== 1) return null;
  const c = dv.getUint16(6, true), n = dv.getUint32(8, true);
  const t = dv.getFloat64(16, true), seq = Number(dv.getBigUint64(24, true));
  if (32 + pad8(c) > buf.byteLength) return null;
  const codes = new Uint8Array(buf, 32, c);
  let o = 32 + pad8(c);
  const cols = {};
  let ids = null;
  for (const code of codes) {
    const spec = COLS.get(code);
    if (!spec) return null;
    const [name, size, T] = spec;
    if (size) {
      if (o + size * n > buf.byteLength) return null;
      cols[name] = new T(buf, o, n);
      o += pad8(size * n);
    } else {
      const strs = new Array(n);
      for (let k = 0; k < n; k++) {
        if (o + 2 > buf.byteLength) return null;
        const len = dv.getUint16(o, true);
        if (o + 2 + len > buf.byteLength) return null;
        strs[k] = utf8.decode(new Uint8Array(buf, o + 2, len));
        o += 2 + len;
      }
      o = pad8(o);
      if (name === 'robot_id') ids = strs;
      else cols[name] = strs;
    }
  }
  return ids ? { t, seq, n, cols, ids } : null;
}

// Writes robot k of frame `f` into the telemetry object `d` (as the JSON frame would, for the
// columns present), reusing its nested objects. One named store per column (no keyed stores: this
// runs for every robot of every frame).
export function fillRobot(d, f, k) {
  const c = f.cols;
  d.robot_id = f.ids[k];
  if (c.worker_id) d.worker_id = c.worker_id[k];
  if (c.health) d.health = HEALTHS[c.health[k]] || 'lost';
  if (c.mode) d.mode = MODES[c.mode[k]] || 'unknown';
  if (c.x) d.x = c.x[k];
  if (c.y) d.y = c.y[k];
  if (c.theta) d.theta = c.theta[k];
  if (c.v_x) d.v_x = c.v_x[k];
  if (c.v_y) d.v_y = c.v_y[k];
  if (c.omega) d.omega = c.omega[k];
  if (c.v_ref) d.v_ref = c.v_ref[k];
  if (c.omega_ref) d.omega_ref = c.omega_ref[k];
  if (c.l_d) d.l_d = c.l_d[k];
  if (c.lookahead_x) {
    const a = d.lookahead || (d.lookahead = [0, 0]);
    a[0] = c.lookahead_x[k];
    a[1] = c.lookahead_y[k];
  }
  if (c.u_left) d.u_left = c.u_left[k];
  if (c.u_right) d.u_right = c.u_right[k];
  if (c.trash_on_board_kg) d.trash_on_board_kg = c.trash_on_board_kg[k];
  if (c.capacity_kg) d.capacity_kg = c.capacity_kg[k];
  if (c.distance_m) d.distance_m = c.distance_m[k];
  if (c.energy_j) d.energy_j = c.energy_j[k];
  if (c.run_id) d.run_id = c.run_id[k] || null;
  if (c.waypoint_index) d.waypoint_index = c.waypoint_index[k];
  if (c.waypoint_count) d.waypoint_count = c.waypoint_count[k];
  if (c.sim_time_s) d.sim_time_s = c.sim_time_s[k];
  if (c.publish_unix_ns) d.publish_unix_ns = Number(c.publish_unix_ns[k]);
  if (c.receive_unix_ns) d.receive_unix_ns = Number(c.receive_unix_ns[k]);
  if (c.current_east_mps) {
    const ce = d.current_estimate || (d.current_estimate = { east_mps: 0, north_mps: 0, speed_mps: 0, to_deg: 0 });
    const e = (ce.east_mps = c.current_east_mps[k]), n = (ce.north_mps = c.current_north_mps[k]);
    // the JSON's two derived figures
    ce.speed_mps = Math.hypot(e, n);
    const deg = (Math.atan2(e, n) * 180) / Math.PI;
    ce.to_deg = deg < 0 ? deg + 360 : deg;
  }
  if (c.drift_x_m) {
    const a = d.drift_m || (d.drift_m = [0, 0]);
    a[0] = c.drift_x_m[k];
    a[1] = c.drift_y_m[k];
  }
}
