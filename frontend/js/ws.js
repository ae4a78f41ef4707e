// @ts-check
// Live WebSocket `/ws`: JSON messages with an `op`, binary frames `<BIdd` header + JPEG.
// Reconnects with exponential backoff (0.5 s … 15 s, jittered) after the server goes away.
// A ping goes out every second; a link silent for SILENT_MS (no frame, message or pong) is
// treated as lost at once, without waiting for TCP to notice a half-open connection.

export const FRAME_HEADER_BYTES = 1 + 4 + 8 + 8;
export const OP_FRAME = 1;
export const PING_MS = 1000;
export const SILENT_MS = 4000;

/** Parse a binary frame packet: opcode u8 | seq u32 | t_capture f64 | t_sent f64 | JPEG. */
export function parseFrame(buffer) {
  const view = new DataView(buffer);
  if (buffer.byteLength < FRAME_HEADER_BYTES || view.getUint8(0) !== OP_FRAME) return null;
  return {
    seq: view.getUint32(1, true),
    tCapture: view.getFloat64(5, true),
    tSent: view.getFloat64(13, true),
    jpeg: new Blob([new Uint8Array(buffer, FRAME_HEADER_BYTES)], { type: "image/jpeg" }),
  };
}

export function backoffDelay(attempt, base = 500, cap = 15000) {
  const exp = Math.min(cap, base * 2 ** attempt);
  return exp * (0.75 + Math.random() * 0.25);
}

/**
 * Keep a connection open.  Handlers: onOpen(), onClose(delayMs), onJson(msg), onFrame(frame).
 * Returns { close() }.
 */
export function connectLive(handlers) {
  let attempt = 0;
  let socket = null;
  let timer = null;
  let closed = false;
  let pinger = null;
  let lastMessage = 0;

  function lost() {
    clearInterval(pinger);
    if (socket) socket.onopen = socket.onmessage = socket.onclose = null;
    if (closed) return;
    const delay = backoffDelay(attempt++);
    handlers.onClose?.(delay);
    timer = setTimeout(open, delay);
  }

  function watch() {
    if (socket.readyState !== 1) return;
    if (performance.now() - lastMessage > SILENT_MS) {
      const dead = socket;
      lost();
      dead.close();
      return;
    }
    socket.send('{"op":"ping"}');
  }

  function open() {
    const proto = location.protocol === "https:" ? "wss:" : "ws:";
    socket = new WebSocket(`${proto}//${location.host}/ws`);
    socket.binaryType = "arraybuffer";
    socket.onopen = () => {
      attempt = 0;
      lastMessage = performance.now();
      handlers.onOpen?.();
      pinger = setInterval(watch, PING_MS);
    };
    socket.onmessage = (ev) => {
      lastMessage = performance.now();
      if (typeof ev.data === "string") {
        let msg;
        try {
          msg = JSON.parse(ev.data);
        } catch {
          return;
        }
        handlers.onJson?.(msg);
      } else {
        const frame = parseFrame(ev.data);
        if (frame) handlers.onFrame?.(frame);
      }
    };
    socket.onclose = lost;
    socket.onerror = () => {}; // onclose follows and schedules the retry
  }

  open();
  return {
    /** Drop the current connection as if the link were lost (reconnects with backoff). */
    drop() {
      const dead = socket;
      lost();
      dead?.close();
    },
    close() {
      closed = true;
      clearTimeout(timer);
      clearInterval(pinger);
      socket?.close();
    },
  };
}
