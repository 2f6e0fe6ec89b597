// Whether the server answers. A request that cannot reach it marks the connection lost:
// the page says so, asks /api/health again with a growing delay (0.5 s doubling to 10 s),
// and once it answers, clears what went stale and calls every `whenBack` listener.
import { $ } from './util.js';

const listeners = new Set();
let lost = false;
let attempt = 0;
let timer = 0;
let waiting = [];

export const isLost = () => lost;

/** Call fn each time the server answers again after it was lost. */
export function whenBack(fn) { listeners.add(fn); }

/** A promise that resolves when the server answers (at once if it does). */
export const back = () => (lost ? new Promise((r) => waiting.push(r)) : Promise.resolve());

/** The delay before attempt k (0-based): 0.5 s, 1 s, 2 s, ... up to 10 s. */
export const backoff = (k) => Math.min(10_000, 500 * 2 ** k);

function say(text) {
  const el = $('#conn');
  el.hidden = !text;
  el.textContent = text || '';
}

/** A request failed without an answer: start asking /api/health until it answers. */
export function markLost() {
  if (lost) return;
  lost = true;
  attempt = 0;
  probe();
}

function probe() {
  const wait = backoff(attempt++);
  say(`The server is not answering. Trying again in ${(wait / 1000).toFixed(1)} s (attempt ${attempt}); the page carries on once it is back.`);
  clearTimeout(timer);
  timer = setTimeout(async () => {
    try {
      const res = await fetch('/api/health', { cache: 'no-store' });
      if (!res.ok) throw new Error(`HTTP ${res.status}`);
    } catch {
      probe();
      return;
    }
    lost = false;
    say('');
    // Errors that only said the server was away are stale now.
    for (const el of document.querySelectorAll('.net-error')) el.remove();
    const w = waiting;
    waiting = [];
    for (const r of w) r();
    for (const fn of listeners) fn();
  }, wait);
}
