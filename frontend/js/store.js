// A tiny observable store: `set(patch)` merges and notifies subscribers on the next frame.

export function createStore(initial) {
  let state = { ...initial };
  const subs = new Set();
  let scheduled = false;

  function flush() {
    scheduled = false;
    for (const fn of subs) fn(state);
  }

  return {
    get: () => state,
    set(patch) {
      state = { ...state, ...patch };
      if (!scheduled) {
        scheduled = true;
        if (document.hidden) setTimeout(flush, 100);
        else requestAnimationFrame(flush);
      }
    },
    subscribe(fn) {
      subs.add(fn);
      fn(state);
      return () => subs.delete(fn);
    },
  };
}
