// Drawing many samples on few pixels: min/max decimation per pixel column, so every peak and
// trough that a full-resolution plot would show is still drawn, at a cost that depends on
// the pixels rather than on the samples once the range is cut down.

/** c[a..b) as a plain array (c may be a Float64Array view, run.cols of a stream). */
const cut = (c, a, b) => Array.prototype.slice.call(c, a, b);

/** First index of sorted t with t[i] >= v (t.length when none). */
export function lowerBound(t, v) {
  let lo = 0;
  let hi = t.length;
  while (lo < hi) { const mid = (lo + hi) >> 1; if (t[mid] < v) lo = mid + 1; else hi = mid; }
  return lo;
}

/** Indices [i0, i1) of the samples in [lo, hi], one more on each side so lines reach the edges. */
export function indexRange(t, lo, hi) {
  return [Math.max(0, lowerBound(t, lo) - 1), Math.min(t.length, lowerBound(t, hi) + 1)];
}

/** Index of the sample of t nearest to v. */
export function nearest(t, v) {
  const i = lowerBound(t, v);
  if (i <= 0) return 0;
  if (i >= t.length) return t.length - 1;
  return v - t[i - 1] <= t[i] - v ? i - 1 : i;
}

/** Bucket [a, e) of cols into out: its first and last time, each y's min and max in order. */
function emit(out, cols, a, e) {
  const t = cols[0];
  const one = e - a === 1;
  out[0].push(t[a]);
  if (!one) out[0].push(t[e - 1]);
  for (let s = 1; s < cols.length; s++) {
    const y = cols[s];
    let lo = null;
    let hi = null;
    let il = 0;
    let ih = 0;
    for (let k = a; k < e; k++) {
      const v = y[k];
      if (v == null) continue;
      if (lo === null || v < lo) { lo = v; il = k; }
      if (hi === null || v > hi) { hi = v; ih = k; }
    }
    if (one) out[s].push(lo);
    else if (il <= ih) out[s].push(lo, hi);
    else out[s].push(hi, lo);
  }
}

/**
 * cols = [t, y1, y2, ...] (y may be shorter, missing values null) cut to [i0, i1): as they
 * are when they have at most 2 * buckets samples, else per bucket of equal time width the
 * first and last time and, for each y, its min and max in the order they occur. The drawn
 * extremes are the true extremes; each is drawn within one bucket of its time.
 */
export function decimate(cols, i0, i1, buckets) {
  const t = cols[0];
  if (i1 - i0 <= 2 * buckets) return cols.map((c) => cut(c, i0, i1));
  const out = cols.map(() => []);
  const t0 = t[i0];
  const span = t[i1 - 1] - t0 || 1;
  let a = i0;
  for (let b = 1; b <= buckets && a < i1; b++) {
    const edge = t0 + (span * b) / buckets;
    let e = a + 1;
    if (b === buckets) e = i1; else while (e < i1 && t[e] < edge) e++;
    emit(out, cols, a, e);
    a = e;
  }
  return out;
}

/**
 * The same decimation for columns that grow while a run streams, on fixed buckets of
 * [0, tEnd]: finished buckets are kept, so each call reads only the new samples and the
 * last, unfinished bucket.
 */
export class Decimator {
  constructor(tEnd, buckets) { Object.assign(this, { w: tEnd / buckets, buckets, done: 0, out: null }); }

  update(cols) {
    const t = cols[0];
    const n = t.length;
    if (n <= 2 * this.buckets) { this.out = null; this.done = 0; return cols.map((c) => cut(c, 0, n)); }
    if (!this.out || n < this.done) { this.out = cols.map(() => []); this.done = 0; }
    const bucket = (v) => Math.min(this.buckets - 1, Math.floor(v / this.w));
    let a = this.done;
    while (a < n) {
      const b = bucket(t[a]);
      let e = a + 1;
      while (e < n && bucket(t[e]) === b) e++;
      if (e === n) break; // the last bucket may still grow
      emit(this.out, cols, a, e);
      a = e;
    }
    this.done = a;
    const all = this.out.map((c) => c.slice());
    if (a < n) emit(all, cols, a, n);
    return all;
  }
}
