// Names and notes of runs, kept in this browser (localStorage), keyed by job id: a student's
// own labels for "kb1 halved" or "the one that crossed", shown wherever the run is named.
const KEY = 'backstep.notes';
const all = () => { try { return JSON.parse(localStorage.getItem(KEY) || '{}'); } catch { return {}; } };

/** {name, note} of a job (empty strings when it has none). */
export const noteOf = (id) => ({ name: '', note: '', ...(all()[id] || {}) });

export function setNote(id, { name = '', note = '' }) {
  const a = all();
  if (!name.trim() && !note.trim()) delete a[id]; else a[id] = { name, note };
  localStorage.setItem(KEY, JSON.stringify(a));
}
