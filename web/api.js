// REST and WebSocket access to the mothership. All URLs are relative to the page's origin.

const TOKEN_KEY = 'skimmer.token';

export class ApiError extends Error {
  constructor(status, code, message) {
    super(message);
    this.status = status;
    this.code = code;
  }
}

// Asks the token in #token-dialog; resolves to the token or null (cancelled).
function askToken(reason) {
  const dlg = document.getElementById('token-dialog');
  const input = document.getElementById('token-input');
  const err = document.getElementById('token-error');
  err.hidden = !reason;
  err.textContent = reason || '';
  input.value = '';
  return new Promise((resolve) => {
    const done = () => {
      dlg.removeEventListener('close', done);
      const tok = dlg.returnValue === 'ok' ? input.value.trim() : '';
      resolve(tok || null);
    };
    dlg.addEventListener('close', done);
    dlg.showModal();
    input.focus();
  });
}

export function hasToken() {
  return !!sessionStorage.getItem(TOKEN_KEY);
}

async function parse(res) {
  const text = await res.text();
  let body = null;
  try {
    body = text ? JSON.parse(text) : null;
  } catch {
    body = null;
  }
  if (!res.ok) {
    const e = body && body.error;
    throw new ApiError(res.status, e?.code || String(res.status), e?.message || text || res.statusText);
  }
  return body;
}

export async function get(path) {
  const res = await fetch(path, { headers: { accept: 'application/json' } });
  return parse(res);
}

// A write: asks the token when none is stored, and again on 401. With {auth: false} (an open
// route such as /plan) no token is asked for, but a stored one is sent, and a 401 still asks.
export function post(path, body, opts) {
  return write('POST', path, body, opts);
}
export function put(path, body, opts) {
  return write('PUT', path, body, opts);
}
async function write(method, path, body, { auth = true } = {}) {
  let reason = null;
  let needToken = auth;
  for (;;) {
    let token = sessionStorage.getItem(TOKEN_KEY);
    if (!token && needToken) {
      token = await askToken(reason);
      if (!token) throw new ApiError(0, 'cancelled', 'no token given');
      sessionStorage.setItem(TOKEN_KEY, token);
    }
    const res = await fetch(path, {
      method,
      headers: { 'content-type': 'application/json', accept: 'application/json', ...(token ? { authorization: `Bearer ${token}` } : {}) },
      body: body === undefined ? undefined : JSON.stringify(body),
    });
    if (res.status === 401) {
      sessionStorage.removeItem(TOKEN_KEY);
      const b = await res.json().catch(() => null);
      reason = token ? `Token refused: ${b?.error?.message || 'unauthorized'}` : null;
      needToken = true;
      continue;
    }
    return parse(res);
  }
}

// Telemetry WebSocket with automatic reconnect (exponential backoff 0.5 s … 10 s, jittered).
// handlers: { onState(frame, chars, t0), onBinaryState(ArrayBuffer, t0), onEvent(event),
// onStatus({state, attempt, retryInMs}) } (t0: performance.now() when the message came). `query`: more of the query, e.g. 'format=binary&fields=x,y'.
export function connectTelemetry(handlers, { hz = 20, query = '' } = {}) {
  const proto = location.protocol === 'https:' ? 'wss:' : 'ws:';
  const url = `${proto}//${location.host}/api/v1/telemetry?hz=${hz}${query ? `&${query}` : ''}`;
  let ws = null;
  let attempt = 0;
  let timer = 0;
  let everOpen = false;
  const status = (state, extra = {}) => handlers.onStatus?.({ state, attempt, everOpen, ...extra });
  function open() {
    status(attempt === 0 ? 'connecting' : 'reconnecting');
    try {
      ws = new WebSocket(url);
      ws.binaryType = 'arraybuffer';
    } catch (e) {
      schedule();
      return;
    }
    ws.onopen = () => {
      attempt = 0;
      everOpen = true;
      status('open');
    };
    ws.onmessage = (m) => {
      const t0 = performance.now(); // the handlers' time counts from here: parsing is part of it
      if (m.data instanceof ArrayBuffer) {
        handlers.onBinaryState?.(m.data, t0);
        return;
      }
      let msg;
      try {
        msg = JSON.parse(m.data);
      } catch {
        return;
      }
      if (msg.type === 'state') handlers.onState?.(msg, m.data.length, t0);
      else if (msg.type === 'event') {
        // tolerate both {"type":"event","event":{kind,…}} and {"type":"event","kind":…}
        const ev = msg.event && typeof msg.event === 'object' ? msg.event : msg;
        handlers.onEvent?.(ev, msg);
      } else handlers.onOther?.(msg);
    };
    ws.onclose = () => {
      ws = null;
      schedule();
    };
    ws.onerror = () => {};
  }
  function schedule() {
    attempt++;
    const base = Math.min(10000, 500 * 2 ** Math.min(attempt - 1, 5));
    const delay = Math.round(base * (0.75 + Math.random() * 0.5));
    status('reconnecting', { retryInMs: delay, retryAt: performance.now() + delay });
    clearTimeout(timer);
    timer = setTimeout(open, delay);
  }
  open();
  return {
    close() {
      clearTimeout(timer);
      if (ws) {
        ws.onclose = null;
        ws.close();
      }
    },
  };
}
