// The instructor's page, #/lab (SPEC 6.6): with the admin token, a form creates a workspace
// and the page keeps its tokens for the join links (CSV); with an instructor's token (or
// once a workspace is chosen), the class table: every student with runs, last activity and,
// for each exercise with a goal, passed or not and the best result, refreshed while the
// page is open. A student's token can be revoked (a new one is made), a workspace deleted.
import { element, button, $, download, timeAgo, fmt } from './util.js';
import { state } from './state.js';

const REFRESH_MS = 5000;
let timer = null;
// The tokens of workspaces created in this page, by workspace id (shown this once).
const sheets = new Map();

async function call(method, path, body) {
  const res = await fetch(path, body === undefined ? { method } : { method, headers: { 'content-type': 'application/json' }, body: JSON.stringify(body) });
  const text = await res.text();
  let data = null;
  try { data = text ? JSON.parse(text) : null; } catch { data = text; }
  if (!res.ok) {
    const e = new Error(data?.error?.details?.[0] ? `${data.error.details[0].path}: ${data.error.details[0].reason}` : data?.error?.message || `HTTP ${res.status}`);
    e.status = res.status;
    throw e;
  }
  return data;
}

function view() {
  let box = $('#lab-view');
  if (!box) {
    box = element('section', { id: 'lab-view', class: 'card', 'aria-labelledby': 'lab-title' });
    $('main.view').prepend(box);
  }
  return box;
}

/** Leaves the page: its refresh stops. */
export function closeLab() {
  clearTimeout(timer);
  timer = null;
  $('#lab-view')?.remove();
}

export async function openLab() {
  document.body.dataset.view = 'lab';
  clearTimeout(timer);
  const box = view();
  box.replaceChildren(element('h2', { id: 'lab-title' }, 'Lab'), element('p', { class: 'muted' }, 'Loading…'));
  let me;
  try { me = await call('GET', '/api/whoami'); } catch (e) { box.replaceChildren(element('h2', { id: 'lab-title' }, 'Lab'), element('p', { role: 'alert' }, `Could not tell who is signed in: ${e.message}`)); return; }
  state.me = me;
  if (!me.auth) {
    box.replaceChildren(element('h2', { id: 'lab-title' }, 'Lab'), element('p', null, 'This server runs without workspaces (start it with --auth and BACKSTEP_ADMIN_TOKEN to run a lab; see docs/LAB.md).'));
    return;
  }
  if (me.role === 'instructor') return showClass(box, me.workspace, me);
  if (me.role !== 'admin') {
    box.replaceChildren(element('h2', { id: 'lab-title' }, 'Lab'), element('p', null, 'This page is for the lab\'s instructor. Your runs are on the main page.'), element('a', { class: 'btn', href: '#/' }, 'Back to my runs'));
    return;
  }
  return showAdmin(box);
}

async function showAdmin(box) {
  const field = (label, input) => element('label', null, label, input);
  const name = element('input', { class: 'in', name: 'name', required: true, pattern: '[A-Za-z0-9_\\-]{1,64}', placeholder: 'lab1' });
  const students = element('input', { class: 'in', name: 'students', type: 'number', min: 1, max: 500, value: 30, required: true });
  const days = element('input', { class: 'in', name: 'expires_in_days', type: 'number', min: 1, max: 3650, value: 120 });
  const running = element('input', { class: 'in', name: 'max_running', type: 'number', min: 1, value: 1 });
  const queued = element('input', { class: 'in', name: 'max_queued', type: 'number', min: 1, value: 4 });
  const error = element('p', { class: 'field-error', role: 'alert', id: 'lab-error' });
  let presets = [];
  try { presets = (await call('GET', '/api/presets')).presets.filter((p) => p.exercise); } catch { /* none */ }
  const exercises = element('fieldset', { class: 'exercises' }, element('legend', null, 'Exercises'),
    presets.length ? presets.map((p) => element('label', { class: 'check' }, element('input', { type: 'checkbox', checked: true, value: p.name }), ` ${p.name} — ${p.exercise.title}`))
      : element('span', { class: 'muted small' }, 'No exercises: start the server with --presets DIR (presets/ ships lab1).'));
  const form = element('form', { id: 'lab-create', onsubmit: 'return false' },
    field('Name', name), field('Students', students), field('Expires in (days)', days),
    field('Runs at once per student', running), field('Queued per student', queued), exercises,
    button('primary', { type: 'submit', id: 'lab-create-btn' }, 'Create workspace'));
  form.onsubmit = async (ev) => {
    ev.preventDefault();
    error.textContent = '';
    const picked = [...exercises.querySelectorAll('input:checked')].map((c) => c.value);
    try {
      const created = await call('POST', '/api/workspaces', {
        name: name.value.trim(), students: Number(students.value), expires_in_days: days.value ? Number(days.value) : null,
        quota: { max_running: Number(running.value) || null, max_queued: Number(queued.value) || null },
        exercises: picked.length < presets.length ? picked : null,
      });
      sheets.set(created.id, created);
      location.hash = `#/lab/${created.id}`;
    } catch (e) { error.textContent = e.message; }
  };
  let list = [];
  try { list = (await call('GET', '/api/workspaces')).workspaces; } catch (e) { error.textContent = e.message; }
  const chosen = location.hash.match(/^#\/lab\/([^/?#]+)/)?.[1];
  box.replaceChildren(element('h2', { id: 'lab-title' }, 'Lab: workspaces'), form, error,
    element('h3', null, 'Workspaces'),
    list.length ? element('ul', { id: 'lab-workspaces' }, list.map((w) => element('li', null, element('a', { href: `#/lab/${w.id}` }, w.name), element('span', { class: 'muted small' }, ` ${w.members.length - 1} students${w.expires_at ? ` · expires ${new Date(w.expires_at).toLocaleDateString()}` : ''}`))))
      : element('p', { class: 'muted' }, 'None yet.'),
    element('div', { id: 'lab-class' }));
  if (chosen) await showClass($('#lab-class'), decodeURIComponent(chosen), { role: 'admin' });
}

function joinLink(token) {
  return `${location.origin}${location.pathname}#token=${encodeURIComponent(token)}`;
}

/** The join links as CSV: member, token, link (the tokens are shown this once). */
function sheetCsv(created) {
  const rows = [['member', 'token', 'join_link']];
  const tokens = [created.instructor_token, ...created.student_tokens];
  created.members.forEach((m, k) => rows.push([m, tokens[k], joinLink(tokens[k])]));
  return rows.map((r) => r.map((x) => `"${String(x).replace(/"/g, '""')}"`).join(',')).join('\r\n') + '\r\n';
}

async function showClass(box, id, me) {
  clearTimeout(timer);
  const created = sheets.get(id);
  const head = element('div', { class: 'lab-head' });
  const table = element('div', { id: 'class-body', 'aria-live': 'polite' });
  const error = element('p', { class: 'field-error', role: 'alert' });
  const actions = element('div', { class: 'actions' });
  if (created) {
    actions.append(button('btn primary', { id: 'join-csv', onclick: () => download(`backstep-${created.name}-join-links.csv`, new Blob([sheetCsv(created)], { type: 'text/csv' })) }, '⬇ Download join links (CSV)'),
      button('btn', { id: 'join-print', onclick: () => printSheet(created) }, 'Printable sheet'));
  }
  if (me.role === 'admin') {
    actions.append(button('btn danger', { id: 'lab-delete', onclick: async () => {
      if (!confirm('Delete this workspace? Every token of it stops at once; its runs stay, for the admin.')) return;
      // The refresh stops first, and one under way ends: neither asks for the deleted class.
      stopped = true;
      clearTimeout(timer);
      await inflight;
      try { await call('DELETE', `/api/workspaces/${encodeURIComponent(id)}`); sheets.delete(id); location.hash = '#/lab'; } catch (e) { stopped = false; error.textContent = e.message; }
    } }, 'Delete workspace'));
  }
  box.replaceChildren(head, actions, error, table);
  let stopped = false;
  let inflight = null;
  const draw = async () => {
    if (!box.isConnected || stopped) return;
    let done;
    inflight = new Promise((r) => { done = r; });
    try {
      const cls = await call('GET', `/api/workspaces/${encodeURIComponent(id)}/class`);
      head.replaceChildren(element('h2', { id: me.role === 'admin' ? null : 'lab-title' }, `Class ${cls.name}`),
        element('p', { class: 'muted small' }, `${cls.students.length} students · refreshed ${new Date().toLocaleTimeString()} (every ${REFRESH_MS / 1000} s)`));
      table.replaceChildren(classTable(cls, id, created, error));
      table.dataset.refreshed = String(Date.now());
    } catch (e) { error.textContent = e.status === 404 ? 'No such workspace (or not yours).' : e.message; return; } finally { done(); }
    if (!stopped) timer = setTimeout(draw, REFRESH_MS);
  };
  await draw();
}

function classTable(cls, id, created, error) {
  const names = Object.keys(cls.exercises);
  const tokens = created ? Object.fromEntries(created.members.map((m, k) => [m, [created.instructor_token, ...created.student_tokens][k]])) : {};
  return element('div', { class: 'table-wrap', tabindex: 0, role: 'region', 'aria-label': 'class table' }, element('table', { id: 'class-table' },
    element('thead', null, element('tr', null, ['student', 'runs', 'last active', ...names.map((n) => `${n}: ${cls.exercises[n]}`), ''].map((x) => element('th', null, x)))),
    element('tbody', null, cls.students.map((s) => element('tr', { dataset: { member: s.member } },
      element('th', { scope: 'row' }, s.member),
      element('td', { class: 'num' }, String(s.runs)),
      element('td', { class: 'muted' }, s.last_active ? timeAgo(s.last_active) : 'not started'),
      ...names.map((n) => {
        const e = s.exercises[n];
        if (!e?.best) return element('td', { class: 'muted', dataset: { exercise: n } }, '—');
        const first = e.best.grade.checks[0];
        return element('td', { class: e.passed ? 'passed' : 'failed', dataset: { exercise: n, passed: String(e.passed) } },
          e.passed ? '✔ passed' : '✘ not yet',
          element('span', { class: 'muted small' }, ` best #${e.best.job.slice(0, 8)}${first ? ` · ${first.metric} ${first.value == null ? '—' : fmt(first.value, 4)}` : ''} · ${e.graded} graded`));
      }),
      element('td', null, button('btn small', { class: 'btn small revoke', 'aria-label': `Revoke token of ${s.member}`, onclick: async (ev) => {
        if (!confirm(`Revoke the token of ${s.member}? Its join link stops working; a new one is made.`)) return;
        try {
          const fresh = await call('POST', `/api/workspaces/${encodeURIComponent(id)}/members/${encodeURIComponent(s.member)}/token`);
          if (created) {
            const k = created.members.indexOf(s.member);
            if (k === 0) created.instructor_token = fresh.token; else if (k > 0) created.student_tokens[k - 1] = fresh.token;
          }
          ev.target.replaceWith(element('span', { class: 'new-token small', dataset: { member: s.member } }, 'new link: ', element('code', null, joinLink(fresh.token))));
        } catch (e) { error.textContent = e.message; }
      } }, 'Revoke token'), tokens[s.member] ? element('a', { class: 'small join', href: joinLink(tokens[s.member]) }, ' join link') : null))))));
}

function printSheet(created) {
  const tokens = [created.instructor_token, ...created.student_tokens];
  const w = window.open('', '_blank');
  if (!w) return;
  const esc = (x) => String(x).replace(/[&<>"]/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' }[c]));
  w.document.write(`<!doctype html><title>${esc(created.name)}: join links</title><style>body{font:14px sans-serif}div{border:1px dashed #999;padding:.8em;margin:.4em 0;break-inside:avoid}code{word-break:break-all}</style>`
    + created.members.map((m, k) => `<div><strong>${esc(created.name)} · ${esc(m)}</strong><br><code>${esc(joinLink(tokens[k]))}</code></div>`).join(''));
  w.document.close();
}
