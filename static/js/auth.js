// Sign-in for a server started with --auth (SPEC 6.6). A classic script loaded before the
// dashboard's modules: it takes a token from a join link (`/#token=...` or `?token=...`)
// or asks for one once, keeps it in localStorage, adds it to every /api request (the
// Authorization header for fetch, `?token=` for websockets and download links) and shows
// who is signed in. Without --auth it does nothing visible.
(function () {
  const KEY = 'backstep.token';
  const query = new URLSearchParams(location.search);
  const fromHash = /(?:^#|&)token=([^&]+)/.exec(location.hash);
  const joined = query.get('token') || (fromHash && decodeURIComponent(fromHash[1]));
  if (joined) {
    localStorage.setItem(KEY, joined);
    query.delete('token');
    const hash = location.hash.replace(/(^#|&)token=[^&]+/, '$1').replace(/^#&/, '#').replace(/^#$/, '');
    history.replaceState(null, '', location.pathname + (query.toString() ? `?${query}` : '') + hash);
  }
  let token = localStorage.getItem(KEY) || '';

  const isApi = (u) => u.origin.replace(/^ws/, 'http') === location.origin && u.pathname.startsWith('/api/');
  const withToken = (url) => {
    const u = new URL(url, location.href);
    if (token && isApi(u)) u.searchParams.set('token', token);
    return u.toString();
  };

  const plainFetch = window.fetch.bind(window);
  window.fetch = async (input, init = {}) => {
    const u = new URL(typeof input === 'string' ? input : input.url, location.href);
    if (token && isApi(u)) {
      const headers = new Headers(init.headers || (typeof input === 'string' ? undefined : input.headers));
      headers.set('authorization', `Bearer ${token}`);
      init = { ...init, headers };
    }
    const res = await plainFetch(input, init);
    // In plain words: a student never needs the API's own explanation of its header.
    if (res.status === 401 && isApi(u)) {
      signIn(token
        ? 'The token kept in this browser is not valid any more: it may have been replaced, or the lab has ended. Paste the new one from your instructor.'
        : 'This lab needs a token: open the join link your instructor gave you, or paste its token here.');
    }
    return res;
  };
  const PlainSocket = window.WebSocket;
  window.WebSocket = class extends PlainSocket {
    constructor(url, protocols) { super(withToken(url), protocols); }
  };
  // Download links to /api/ carry the token as a query parameter.
  document.addEventListener('click', (ev) => {
    const a = ev.target.closest && ev.target.closest('a[href^="/api/"]');
    if (a && token) a.href = withToken(a.getAttribute('href'));
  }, true);

  let asking = false;
  function signIn(reason) {
    if (asking) return;
    asking = true;
    const box = document.createElement('div');
    box.id = 'signin';
    box.setAttribute('role', 'dialog');
    box.setAttribute('aria-modal', 'true');
    box.setAttribute('aria-labelledby', 'signin-title');
    box.setAttribute('aria-describedby', 'signin-reason');
    box.style.cssText = 'position:fixed;inset:0;background:rgba(0,0,0,.45);display:flex;align-items:center;justify-content:center;z-index:1000';
    box.innerHTML = '<form style="background:#fff;color:#111;padding:1.5em;border-radius:8px;max-width:28em;font:inherit">'
      + '<h2 id="signin-title" style="margin-top:0">Sign in to this lab</h2><p class="reason" id="signin-reason"></p>'
      + '<label>Token <input name="token" autocomplete="off" style="width:100%" required></label>'
      + '<p><button type="submit" class="btn">Sign in</button></p>'
      + '<p class="small">Your instructor gave you a token or a join link. It is kept in this browser only.</p></form>';
    box.querySelector('.reason').textContent = reason;
    box.querySelector('form').onsubmit = (ev) => {
      ev.preventDefault();
      localStorage.setItem(KEY, box.querySelector('input').value.trim());
      location.reload();
    };
    document.body.appendChild(box);
    box.querySelector('input').focus();
  }

  function signOut() {
    localStorage.removeItem(KEY);
    token = '';
    location.reload();
  }

  async function showWho() {
    const res = await window.fetch('/api/whoami').catch(() => null);
    if (!res || !res.ok) return;
    const me = await res.json();
    window.__backstepAuth = me;
    if (!me.auth) return;
    const nav = document.querySelector('header nav') || document.body;
    const who = document.createElement('span');
    who.id = 'who';
    who.className = 'muted small';
    who.textContent = me.role === 'admin' ? 'Signed in as the admin'
      : `Signed in as ${me.member} (${me.role}, ${me.workspace_name})`;
    const out = document.createElement('button');
    out.type = 'button';
    out.className = 'btn small';
    out.textContent = 'Sign out';
    out.onclick = signOut;
    nav.append(who, out);
  }
  if (document.readyState === 'loading') document.addEventListener('DOMContentLoaded', showWho); else showWho();
})();
