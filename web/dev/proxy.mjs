#!/usr/bin/env node
// Development only: serves the page from web/ on disk and forwards everything under /api/ (REST and
// the telemetry WebSocket) to a running mothership, so an edit shows on reload without rebuilding
// the mothership (which embeds the page at build time). It serves exactly the files web/FILES lists,
// with their MIME types, as the mothership does; it implements no API of its own.
//
//   node web/dev/proxy.mjs [--port 8091] [--to http://127.0.0.1:8090]
import fs from 'node:fs';
import http from 'node:http';
import net from 'node:net';
import path from 'node:path';

const args = process.argv.slice(2);
const opt = (name, dflt) => (args.includes(name) ? args[args.indexOf(name) + 1] : dflt);
const port = Number(opt('--port', '8091'));
const to = new URL(opt('--to', 'http://127.0.0.1:8090'));
const dir = path.join(path.dirname(new URL(import.meta.url).pathname), '..');
const files = new Map(
  fs.readFileSync(path.join(dir, 'FILES'), 'utf8')
    .split('\n')
    .filter((l) => l.trim())
    .map((l) => [l.slice(0, l.indexOf(' ')), l.slice(l.indexOf(' ') + 1)]),
);

const server = http.createServer((req, res) => {
  const url = new URL(req.url, 'http://x');
  if (url.pathname.startsWith('/api/')) {
    const fwd = http.request({ host: to.hostname, port: to.port, method: req.method, path: req.url, headers: { ...req.headers, host: to.host } }, (up) => {
      res.writeHead(up.statusCode, up.headers);
      up.pipe(res);
    });
    fwd.on('error', (e) => {
      res.writeHead(502, { 'content-type': 'application/json' });
      res.end(JSON.stringify({ error: { code: 'bad_gateway', message: `mothership at ${to.host}: ${e.message}` } }));
    });
    req.pipe(fwd);
    return;
  }
  const name = url.pathname === '/' ? 'index.html' : url.pathname.slice(1);
  if (!files.has(name)) {
    res.writeHead(404, { 'content-type': 'text/plain' });
    res.end(`${name} is not in web/FILES\n`);
    return;
  }
  res.writeHead(200, { 'content-type': files.get(name), 'cache-control': 'no-cache' });
  res.end(fs.readFileSync(path.join(dir, name)));
});

// The WebSocket upgrade: replay the request to the mothership and splice the two sockets.
server.on('upgrade', (req, socket, head) => {
  const up = net.connect(Number(to.port), to.hostname, () => {
    const headers = Object.entries({ ...req.headers, host: to.host }).map(([k, v]) => `${k}: ${v}\r\n`);
    up.write(`${req.method} ${req.url} HTTP/1.1\r\n${headers.join('')}\r\n`);
    up.write(head);
    up.pipe(socket);
    socket.pipe(up);
  });
  up.on('error', () => socket.destroy());
  socket.on('error', () => up.destroy());
});

server.listen(port, '127.0.0.1', () => console.log(`web/ on http://127.0.0.1:${port}/, /api/ forwarded to ${to.origin}`));
