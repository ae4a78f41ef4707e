// @ts-check
// A tiny observable store with per-panel subscriptions.  `set(patch)` merges (unchanged keys
// keep their identity) and schedules one flush on the next frame; at the flush each subscriber
// runs only if one of the keys it declared changed identity since its own last run, so a
// telemetry message redraws the panels that show telemetry and leaves the others alone.
// `renders[name]` counts each named subscriber's runs (for the console and the tests).

const defaultSchedule = (fn) => {
  if (typeof document !== "undefined" && document.hidden) setTimeout(fn, 100);
  else if (typeof requestAnimationFrame === "function") requestAnimationFrame(fn);
  else setTimeout(fn, 0);
};

/** True when `keys` (null: any key) name a slice that differs between `a` and `b`. */
export function sliceChanged(a, b, keys) {
  if (a === b) return false;
  if (!a || !keys) return true;
  return keys.some((k) => a[k] !== b[k]);
}

export function createStore(initial, { schedule = defaultSchedule } = {}) {
  let state = { ...initial };
  const subs = new Set();
  const renders = {};
  let scheduled = false;

  function run(sub) {
    sub.last = state;
    renders[sub.name] = (renders[sub.name] || 0) + 1;
    sub.fn(state);
  }

  function flush() {
    scheduled = false;
    for (const sub of subs) if (sliceChanged(sub.last, state, sub.keys)) run(sub);
  }

  return {
    get: () => state,
    renders,
    set(patch) {
      state = { ...state, ...patch };
      if (!scheduled) {
        scheduled = true;
        schedule(flush);
      }
    },
    /**
     * Call `fn(state)` now and after every flush in which one of `keys` changed (all keys
     * when omitted).  `name` labels its counter in `renders`.  Returns an unsubscribe.
     */
    subscribe(fn, { keys = null, name = fn.name || "anonymous" } = {}) {
      const sub = { fn, keys, name, last: null };
      subs.add(sub);
      run(sub);
      return () => subs.delete(sub);
    },
  };
}
