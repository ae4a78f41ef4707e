// Live WebSocket `/ws`: JSON messages with an `op`, binary frames `<BIdd` header + JPEG.
// Reconnects with exponential backoff (0.5 s … 15 s, jittered) after the server goes away.

export const FRAME_HEADER_BYTES = 1 + 4 + 8 + 8;
export const OP_FRAME = 1;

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

  function open() {
    const proto = location.protocol === "https:" ? "wss:" : "ws:";
    socket = new WebSocket(`${proto}//${location.host}/ws`);
    socket.binaryType = "arraybuffer";
    socket.onopen = () => {
      attempt = 0;
      handlers.onOpen?.();
      pinger = setInterval(() => socket.readyState === 1 && socket.send('{"op":"ping"}'), 10000);
    };
    socket.onmessage = (ev) => {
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
    socket.onclose = () => {
      clearInterval(pinger);
      if (closed) return;
      const delay = backoffDelay(attempt++);
      handlers.onClose?.(delay);
      timer = setTimeout(open, delay);
    };
    socket.onerror = () => {}; // onclose follows and schedules the retry
  }

  open();
  return {
    close() {
      closed = true;
      clearTimeout(timer);
      socket?.close();
    },
  };
}
