// Why a run ended early, in words: where (time, channel), why (which bound), and the signal
// that drove it there, derived from the summary the final frame carries (SPEC 2.6):
// z_i = x_i − α_(i−1) (SPEC 2.4), so at the crossing α_(i−1) = x_i − z_i.
import { fmt, sub } from './util.js';

const abs = (v) => fmt(Math.abs(v), 4);

/** One or two sentences for a run's ended_at (null when it ran to t_end). */
export function explainEnd(summary, spec) {
  const ended = summary?.ended_at;
  if (!ended) return null;
  const at = `at t = ${fmt(ended.time, 4)} s`;
  const i = ended.channel;
  if (ended.reason === 'barrier_crossed' && i != null && ended.value != null) {
    const kb = spec?.controller?.kb || [];
    if (i === 1) {
      return `z₁ = y − y_d reached ${fmt(ended.value, 4)} ${at}: |z₁| = ${abs(ended.value)} ≥ kb₁ = ${fmt(ended.bound, 4)}, so the output left the band y_d ± kb₁ and the barrier law is undefined from there on.`;
    }
    // x_i moves little in one step; its largest size before the crossing bounds it.
    const xMax = summary.max_abs_x?.[i - 1];
    const a = `α${sub(i - 1)}`;
    const z = `z${sub(i)} = x${sub(i)} − ${a}`;
    if (xMax != null && Math.abs(ended.value) >= 2 * xMax) {
      const alpha = -ended.value;
      return `${a} reached ≈ ${fmt(alpha, 3)} ${at} (x${sub(i)} stayed within ±${fmt(xMax, 3)}), so ${z} = ${fmt(ended.value, 4)} left its barrier ±kb${sub(i)} = ${fmt(ended.bound, 4)}. `
        + `${a} has the terms z³/(2D) and 3z/(4D^(1/3)) with D = kb${sub(i - 1)}⁴ − z${sub(i - 1)}⁴ (SPEC 2.4): a small kb${sub(i - 1)}${kb[i - 2] != null ? ` (here ${fmt(kb[i - 2], 4)})` : ''} makes D tiny and ${a} large.`;
    }
    return `x${sub(i)} moved away from ${a}: ${z} reached ${fmt(ended.value, 4)} ${at}, |z${sub(i)}| = ${abs(ended.value)} ≥ kb${sub(i)} = ${fmt(ended.bound, 4)}.`;
  }
  if (ended.reason === 'state_violation' && i != null && ended.value != null) {
    return `x${sub(i)} reached ${fmt(ended.value, 4)} ${at}: |x${sub(i)}| = ${abs(ended.value)} ≥ kc${sub(i)} = ${fmt(ended.bound, 4)}, and the spec stops at a state violation (sim.on_state_violation = stop).`;
  }
  if (ended.reason === 'diverged') return `A value became infinite or NaN ${at}; the plots end at the last finite sample.`;
  if (ended.reason === 'cancelled') return `The run was cancelled ${at}; everything computed until then is kept.`;
  return null;
}
