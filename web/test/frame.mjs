#!/usr/bin/env node
// The dashboard's binary-frame reader (web/frame.js) against the mothership's writer, through the
// pinned version-1 frame: web/test/fixtures/state-frame-v1.bin is what server/src/api/frame.rs
// writes for three robots (its test `the_binary_frame_is_the_pinned_version_1` checks that), and
// state-frame-v1.json is their JSON. Every field of every robot read with decodeFrame/fillRobot
// must equal the JSON's (f32 columns: the JSON value rounded to f32). Also: a cut, empty, foreign
// or version-2 message reads as null, never a throw. Exits 1 on any difference. No server needed.
//
//   node web/test/frame.mjs
import fs from 'node:fs';
import { decodeFrame, fillRobot } from '../frame.js';

const dir = new URL('./fixtures/', import.meta.url);
const bin = fs.readFileSync(new URL('state-frame-v1.bin', dir));
const buf = bin.buffer.slice(bin.byteOffset, bin.byteOffset + bin.byteLength);
const json = JSON.parse(fs.readFileSync(new URL('state-frame-v1.json', dir), 'utf8'));
const fail = (msg) => {
  console.error(`FAIL frame: ${msg}`);
  process.exit(1);
};

const F32 = new Set(['theta', 'v_x', 'v_y', 'omega', 'v_ref', 'omega_ref', 'l_d', 'u_left', 'u_right', 'trash_on_board_kg', 'capacity_kg', 'distance_m', 'energy_j', 'drift_m', 'east_mps', 'north_mps']);
const f = decodeFrame(buf);
if (!f) fail('the pinned frame did not decode');
if (f.t !== 1797000000.25 || f.seq !== 7) fail(`t ${f.t}, seq ${f.seq}`);
if (f.n !== json.length) fail(`${f.n} robots, the JSON has ${json.length}`);
let checked = 0;
function same(key, b, j, path) {
  if (Array.isArray(j) || (j && typeof j === 'object')) {
    if (!b || typeof b !== 'object') fail(`${path}: ${JSON.stringify(b)}, JSON ${JSON.stringify(j)}`);
    for (const q of Object.keys(j)) same(Array.isArray(j) ? key : q, b[q], j[q], `${path}.${q}`);
    return;
  }
  let ok;
  if (key === 'speed_mps' || key === 'to_deg') ok = Math.abs(b - j) <= 1e-5 * Math.max(1, Math.abs(j)); // from the f32 components
  else if (typeof j === 'number' && F32.has(key)) ok = b === Math.fround(j);
  else ok = b === j;
  if (!ok) fail(`${path}: binary ${JSON.stringify(b)}, JSON ${JSON.stringify(j)}`);
  checked++;
}
for (let k = 0; k < f.n; k++) {
  const d = {};
  fillRobot(d, f, k);
  const j = json[k];
  for (const key of Object.keys(j)) same(key, d[key], j[key], `${j.robot_id}.${key}`);
  for (const key of Object.keys(d)) if (!(key in j)) fail(`${j.robot_id}: ${key} is not in the JSON`);
}
for (const [what, b] of [
  ['cut', buf.slice(0, buf.byteLength - 5)],
  ['cut in the header', buf.slice(0, 40)],
  ['empty', new ArrayBuffer(0)],
  ['foreign', new TextEncoder().encode('{"type":"state","t":0,"seq":1,"robots":[]}').buffer],
  ['version 2', (() => { const c = buf.slice(0); new DataView(c).setUint16(4, 2, true); return c; })()],
  ['unknown column', (() => { const c = buf.slice(0); new Uint8Array(c)[32] = 99; return c; })()],
]) {
  let r;
  try {
    r = decodeFrame(b);
  } catch (e) {
    fail(`a ${what} message threw ${e}`);
  }
  if (r !== null) fail(`a ${what} message decoded`);
}
console.log(`PASS frame: ${f.n} robots, ${checked} values equal between the pinned binary frame (${buf.byteLength} B) and its JSON; cut, empty, foreign, v2 and unknown-column messages read as null`);
