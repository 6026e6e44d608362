#!/usr/bin/env node
// Bytes per telemetry state frame, JSON and binary, every field and the dashboard's (BENCHMARKS.md
// "Telemetry frames"): reads FRAMES state frames of each kind from a running mothership.
//
//   node --experimental-websocket web/test/frame-sizes.mjs BASE_URL [FRAMES=20]
import { DASHBOARD_FIELDS } from '../frame.js';

const base = process.argv[2].replace(/\/$/, '').replace(/^http/, 'ws');
const n = Number(process.argv[3] || 20);
const dash = DASHBOARD_FIELDS.join(',');
const kinds = [
  ['JSON, every field', ''],
  ['JSON, the dashboard\'s fields', `&fields=${dash}`],
  ['binary, every field', '&format=binary'],
  ['binary, the dashboard\'s fields', `&format=binary&fields=${dash}`],
  ['binary, x,y,theta,mode', '&format=binary&fields=x,y,theta,mode'],
];

function measure(query) {
  return new Promise((resolve, reject) => {
    const ws = new WebSocket(`${base}/api/v1/telemetry?hz=20${query}`);
    ws.binaryType = 'arraybuffer';
    let k = 0, bytes = 0, robots = 0;
    const timer = setTimeout(() => reject(new Error(`${query}: ${k} frames in 30 s`)), 30000);
    ws.onmessage = (m) => {
      let len;
      if (m.data instanceof ArrayBuffer) {
        len = m.data.byteLength;
        robots = new DataView(m.data).getUint32(8, true);
      } else {
        if (!m.data.startsWith('{"type":"state"')) return; // events
        len = Buffer.byteLength(m.data);
        robots = JSON.parse(m.data).robots.length;
      }
      bytes += len;
      if (++k === n) {
        clearTimeout(timer);
        ws.close();
        resolve({ robots, mean_bytes: Math.round(bytes / k) });
      }
    };
    ws.onerror = () => reject(new Error(`${query}: WebSocket error`));
  });
}

for (const [label, q] of kinds) {
  const r = await measure(q);
  console.log(`${label.padEnd(32)} ${String(r.robots).padStart(5)} robots  ${String(r.mean_bytes).padStart(8)} B/frame  ${(r.mean_bytes / r.robots).toFixed(1).padStart(6)} B/robot`);
}
