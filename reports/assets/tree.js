/* Interactive event tree of a uam-det report (data packed by reports/tree_data.py).
 * No library, no network: the data is inline, zlib + base64, inflated by DecompressionStream.
 * URL fragment, e.g. report.html#search=rshaft&expand=all&class=catastrophic&minp=1e-9
 * &group=component,effect,window&show=BRANCH_ID, sets the controls (group: the levels of each
 * fault, in that order; show: open the path to that leaf and its details); the sums go in
 * table.tv-sums. */
(function () {
  'use strict';
  var KEYS = ['component', 'effect', 'phase', 'window'];
  var DEFAULT_KEYS = ['component', 'effect', 'window'];
  var MAX_CHILDREN = 200;  // leaves listed under one node before "n more"
  var MAX_VISIBLE = 5000;  // nodes drawn by "expand all"

  function esc(s) {
    return String(s).replace(/[&<>"]/g, function (c) {
      return {'&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;'}[c];
    });
  }
  function fmt(p) { return p === 0 ? '0' : p.toExponential(3); }
  function inflate(b64) {
    var s = atob(b64), bytes = new Uint8Array(s.length);
    for (var i = 0; i < s.length; i++) bytes[i] = s.charCodeAt(i);
    var stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream('deflate'));
    return new Response(stream).text().then(JSON.parse);
  }
  function fragment() {
    var out = {};
    location.hash.replace(/^#/, '').split('&').forEach(function (kv) {
      var i = kv.indexOf('=');
      if (i > 0) out[kv.slice(0, i)] = decodeURIComponent(kv.slice(i + 1));
    });
    return out;
  }

  function Explorer(el, meta, idx, q) {
    this.el = el; this.meta = meta; this.idx = idx; this.chunks = {};
    var n = idx.id.length, nm = idx.names, st = idx.steps, i, s;
    this.start = new Int32Array(n + 1);
    for (i = 0; i < n; i++) this.start[i + 1] = this.start[i] + idx.depth[i];
    this.path = new Array(n);
    this.text = new Array(n);
    var lo = 0;
    for (i = 0; i < n; i++) {
      var faults = [], words = [];
      for (s = this.start[i]; s < this.start[i + 1]; s++) {
        var f = nm.component[st.component[s]] + '.' + nm.effect[st.effect[s]] + '@' +
          nm.window[st.window[s]];
        faults.push(f);
        words.push(f + ' ' + nm.phase[st.phase[s]]);
      }
      this.path[i] = faults.join(' > ');
      this.text[i] = words.join(' > ').toLowerCase();
      if (idx.m[i] > 0) lo = Math.min(lo, Math.floor(Math.log10(idx.m[i])));
    }
    this.logMin = lo - 1;
    this.opened = {'': true};
    this.expandAll = q.expand === 'all';
    this.build(q);
    this.update();
    if (q.show) this.reveal(parseInt(q.show, 10));
    // since navigation start; virtual time (not wall time) under --virtual-time-budget
    el.dataset.renderMs = performance.now().toFixed(0);
    el.dataset.ready = '1';
  }

  Explorer.prototype.build = function (q) {
    var meta = this.meta, self = this;
    var classes = q['class'] ? q['class'].split(',') : meta.classes;
    var keys = (q.group ? q.group.split(',') : DEFAULT_KEYS).filter(function (k) {
      return KEYS.indexOf(k) >= 0;
    });
    var order = keys.concat(KEYS.filter(function (k) { return keys.indexOf(k) < 0; }));
    var checks = function (name, list, on, text) {
      return list.map(function (v) {
        return '<label' + text(v) + '><input type="checkbox" name="' + name + '" value="' + v +
          '"' + (on.indexOf(v) >= 0 ? ' checked' : '') + '>' + esc(v) + '</label>';
      }).join(' ');
    };
    this.el.innerHTML =
      '<div class="tv-bar"><input type="search" class="tv-search" placeholder="search: motor2, ' +
      'shaft_break, cruise" value="' + esc(q.search || '') + '"> ' +
      '<span>classes: ' + checks('cls', meta.classes, classes, function (c) {
        return ' class="tv-c" style="border-color:' + meta.colours[meta.classes.indexOf(c)] + '"';
      }) + '</span> <label>min P per flight <input class="tv-minp" size="7" value="' +
      esc(q.minp || '0') + '"></label> <span>group each fault by: ' +
      checks('grp', order, keys, function () { return ''; }) +
      '</span> <button class="tv-expand">expand all</button> ' +
      '<button class="tv-fold">fold all</button></div>' +
      '<table class="tv-sums"></table><div class="tv-body"><div class="tv-tree"></div>' +
      '<div class="tv-detail"><p>Click a node to see its path, probabilities and outcome.</p>' +
      '</div></div>';
    var find = function (sel) { return self.el.querySelector(sel); };
    var timer = null;
    find('.tv-search').addEventListener('input', function () {
      clearTimeout(timer);
      timer = setTimeout(function () { self.update(); }, 150);
    });
    this.el.querySelectorAll('input[type=checkbox], .tv-minp').forEach(function (x) {
      x.addEventListener('change', function () { self.update(); });
    });
    find('.tv-expand').addEventListener('click', function () {
      self.expandAll = true; self.update();
    });
    find('.tv-fold').addEventListener('click', function () {
      self.expandAll = false; self.opened = {'': true}; self.update();
    });
    find('.tv-tree').addEventListener('click', function (ev) {
      var row = ev.target.closest('.tn');
      if (!row) return;
      var node = self.nodes[row.dataset.key];
      if (node.kind !== 'leaf' && node.kind !== 'more') {
        if (self.opened[node.key]) delete self.opened[node.key]; else self.opened[node.key] = true;
        self.expandAll = false;
        self.render();
      }
      self.show(node);
    });
  };

  Explorer.prototype.checked = function (name) {
    return Array.prototype.map.call(
      this.el.querySelectorAll('input[name=' + name + ']:checked'), function (x) {
        return x.value;
      });
  };

  /* Leaves passing the class filter, the minimum probability and every search word. */
  Explorer.prototype.update = function () {
    var idx = this.idx, meta = this.meta;
    var on = this.checked('cls').map(function (c) { return meta.classes.indexOf(c); });
    var minp = parseFloat(this.el.querySelector('.tv-minp').value) || 0;
    var words = this.el.querySelector('.tv-search').value.toLowerCase().split(/\s+/)
      .filter(Boolean);
    var keys = this.checked('grp');
    this.keys = keys.length ? keys : DEFAULT_KEYS;
    this.words = words;
    var rows = [];
    for (var i = 0; i < idx.id.length; i++) {
      if (on.indexOf(idx.cls[i]) < 0 || idx.m[i] < minp) continue;
      var t = this.text[i], ok = true;
      for (var w = 0; w < words.length && ok; w++) ok = t.indexOf(words[w]) >= 0;
      if (ok) rows.push(i);
    }
    if (words.length && rows.length <= MAX_CHILDREN) this.expandAll = true;  // few matches: open
    this.root = this.node('group', '', 'nominal flight', rows, 0, 0, []);
    this.sums(rows);
    this.render();
  };

  Explorer.prototype.node = function (kind, key, label, rows, step, level, trail) {
    var m = 0, byClass = this.meta.classes.map(function () { return 0; });
    for (var k = 0; k < rows.length; k++) {
      m += this.idx.m[rows[k]];
      byClass[this.idx.cls[rows[k]]] += this.idx.m[rows[k]];
    }
    var hit = this.words.some(function (w) { return label.toLowerCase().indexOf(w) >= 0; });
    return {kind: kind, key: key, label: label, rows: rows, step: step, level: level,
            trail: trail.concat([label]), mass: m, byClass: byClass, hit: hit};
  };

  Explorer.prototype.groupLabel = function (key, code, level, step) {
    var name = this.idx.names[key][code];
    var text = key === 'window' ? '@ ' + name + ' s' : key === 'phase' ? 'in ' + name : name;
    return level === 0 ? 'fault ' + (step + 1) + ': ' + text : text;
  };

  Explorer.prototype.children = function (node) {
    if (node.kind === 'leaf' || node.kind === 'more') return [];
    if (node.kind === 'end') return this.leaves(node, node.rows);
    var idx = this.idx, k = node.step, j = node.level, key = this.keys[j];
    var ended = [], groups = new Map();
    for (var a = 0; a < node.rows.length; a++) {
      var r = node.rows[a];
      if (idx.depth[r] <= k) { ended.push(r); continue; }
      var code = idx.steps[key][this.start[r] + k];
      if (!groups.has(code)) groups.set(code, []);
      groups.get(code).push(r);
    }
    if (!groups.size) return this.leaves(node, ended);
    var last = j + 1 >= this.keys.length, self = this, out = [];
    if (ended.length) {
      out.push(this.node('end', node.key + '/end', '(no further fault)', ended, k, j, node.trail));
    }
    groups.forEach(function (rows, code) {
      out.push(self.node('group', node.key + '/' + key + code, self.groupLabel(key, code, j, k),
                         rows, last ? k + 1 : k, last ? 0 : j + 1, node.trail));
    });
    return out.sort(function (x, y) {
      return y.mass - x.mass || x.label.localeCompare(y.label, 'en', {numeric: true});
    });
  };

  /* One node per leaf (rows are already most probable first), the rest summed up. */
  Explorer.prototype.leaves = function (node, rows) {
    var out = [], cls = this.meta.classes;
    for (var a = 0; a < Math.min(rows.length, MAX_CHILDREN); a++) {
      var r = rows[a];
      var n = this.node('leaf', node.key + '#' + r, 'branch ' + this.idx.id[r] + ' (' +
        cls[this.idx.cls[r]] + '): ' + (this.path[r] || '(no fault)'), [r], 0, 0, node.trail);
      n.row = r;
      out.push(n);
    }
    if (rows.length > MAX_CHILDREN) {
      out.push(this.node('more', node.key + '#more', '… ' + (rows.length - MAX_CHILDREN) +
        ' more leaves', rows.slice(MAX_CHILDREN), 0, 0, node.trail));
    }
    return out;
  };

  /* Open the nodes down to the leaf of branch ``id`` and show its details. */
  Explorer.prototype.reveal = function (id) {
    var r = this.idx.id.indexOf(id), node = this.root;
    if (r < 0) return;
    var holds = function (c) { return c.rows.indexOf(r) >= 0; };
    while (node && node.kind !== 'leaf') {
      this.opened[node.key] = true;
      node = this.children(node).filter(holds)[0];
    }
    this.render();
    if (node) this.show(node);
  };

  Explorer.prototype.render = function () {
    var self = this, html = [], count = 0;
    this.nodes = {};
    var walk = function (node, depth) {
      if (count >= MAX_VISIBLE) return;
      count++;
      self.nodes[node.key] = node;
      var open = self.opened[node.key] || self.expandAll;
      var kids = open ? self.children(node) : null;
      if (self.expandAll && kids && kids.length) self.opened[node.key] = true;
      html.push(self.row(node, depth, kids));
      if (kids) kids.forEach(function (c) { walk(c, depth + 1); });
    };
    walk(this.root, 0);
    var tree = this.el.querySelector('.tv-tree');
    tree.innerHTML = html.join('');
    tree.dataset.visible = String(count);
  };

  Explorer.prototype.row = function (node, depth, kids) {
    var meta = this.meta, lo = this.logMin;
    var leafy = node.kind === 'leaf' || node.kind === 'more';
    var icon = leafy ? '·' : kids ? '▾' : '▸';
    var width = node.mass > 0 ? Math.max(1, (Math.log10(node.mass) - lo) / -lo * 100) : 0;
    var segs = node.byClass.map(function (m, c) {
      return m > 0 ? '<i style="width:' + (100 * m / node.mass).toFixed(2) + '%;background:' +
        meta.colours[c] + '"></i>' : '';
    }).join('');
    var extra = node.kind === 'leaf' ? ' data-branch="' + this.idx.id[node.row] +
      '" data-path="' + esc(this.path[node.row]) + '"' : '';
    return '<div class="tn k-' + node.kind + (node.hit ? ' hit' : '') + '" data-key="' +
      esc(node.key) + '" data-mass="' + node.mass + '"' + extra + ' style="padding-left:' +
      (depth * 16) + 'px"><span class="tg">' + icon + '</span><span class="lb" title="' +
      esc(node.label) + '">' + esc(node.label) + '</span><span class="bar"><span style="width:' + width.toFixed(1) +
      '%">' + segs + '</span></span><span class="pm">' + fmt(node.mass) + '</span></div>';
  };

  /* Mass per class of the leaves shown (search and filters applied), into the DOM. */
  Explorer.prototype.sums = function (rows) {
    var meta = this.meta, byClass = meta.classes.map(function () { return 0; });
    var count = byClass.slice();
    for (var a = 0; a < rows.length; a++) {
      byClass[this.idx.cls[rows[a]]] += this.idx.m[rows[a]];
      count[this.idx.cls[rows[a]]]++;
    }
    var head = '<tr><th>class</th><th>leaves shown</th><th>P per flight</th>' +
      '<th>P per flight hour</th></tr>';
    this.el.querySelector('.tv-sums').innerHTML = head + meta.classes.map(function (c, k) {
      return '<tr><td class="o-' + c + '">' + c + '</td><td>' + count[k] + '</td>' +
        '<td data-class="' + c + '" data-mass="' + byClass[k] + '">' + fmt(byClass[k]) +
        '</td><td>' + fmt(byClass[k] / meta.hours) + '</td></tr>';
    }).join('');
  };

  Explorer.prototype.detail = function (r) {
    var c = Math.floor(r / this.meta.chunk), self = this;
    if (!this.chunks[c]) this.chunks[c] = inflate(this.meta.details[c]);
    return this.chunks[c].then(function (d) {
      var k = r % self.meta.chunk, out = {abs: d.abs[k], decided_by: d.decided_by[k],
                                          mitigation: d.mitigation[k], metrics: {}};
      Object.keys(d.metrics).forEach(function (n) { out.metrics[n] = d.metrics[n][k]; });
      return out;
    });
  };

  Explorer.prototype.show = function (node) {
    var meta = this.meta, self = this, panel = this.el.querySelector('.tv-detail');
    var probs = '<table><tr><th>class</th><th>P per flight</th><th>P per flight hour</th></tr>' +
      meta.classes.map(function (c, k) {
        return node.byClass[k] > 0 ? '<tr><td class="o-' + c + '">' + c + '</td><td>' +
          fmt(node.byClass[k]) + '</td><td>' + fmt(node.byClass[k] / meta.hours) + '</td></tr>'
          : '';
      }).join('') + '</table>';
    var head = '<h4>' + esc(node.label) + '</h4><p class="tv-trail">' +
      node.trail.map(esc).join(' → ') + '</p><p>' + node.rows.length +
      (node.rows.length === 1 ? ' leaf; ' : ' leaves; ') +
      fmt(node.mass) + ' per flight, ' + fmt(node.mass / meta.hours) + ' per flight hour</p>';
    panel.innerHTML = head + probs;
    if (node.kind !== 'leaf') return;
    var r = node.row, id = this.idx.id[r];
    this.detail(r).then(function (d) {
      var metrics = meta.metrics.map(function (nu) {
        var v = d.metrics[nu[0]];
        return '<tr><td>' + nu[0] + ' [' + nu[1] + ']</td><td>' + (v === null ? '—' : v) +
          '</td></tr>';
      }).join('');
      var fig = document.getElementById('transient-' + id), plot;
      if (fig) plot = fig.outerHTML.replace(/ id="[^"]*"/, '');
      else if (meta.recorded.indexOf(id) >= 0) {
        plot = '<p>Time series recorded (timeseries/branch_' + String(id).padStart(6, '0') +
          '.parquet), not drawn in this page.</p>';
      }
      else plot = '<p>No time series recorded for this branch.</p>';
      panel.innerHTML = head + '<p>Path: <b>' + esc(self.path[r] || '(no fault)') + '</b><br>' +
        'Outcome: <b class="o-' + meta.classes[self.idx.cls[r]] + '">' +
        meta.classes[self.idx.cls[r]] + '</b>, decided by ' + esc(d.decided_by || 'n/a') +
        '; mitigation ' + esc(d.mitigation || 'n/a') + '<br>Path probability ' + fmt(d.abs) +
        ' per flight; held as a leaf ' + fmt(self.idx.m[r]) + ' per flight, ' +
        fmt(self.idx.m[r] / meta.hours) + ' per flight hour</p>' + plot +
        '<table class="tv-metrics"><tr><th>metric</th><th>value</th></tr>' + metrics + '</table>';
      panel.dataset.branch = String(id);
    });
  };

  document.querySelectorAll('.det-tree').forEach(function (el) {
    var meta = JSON.parse(document.getElementById(el.dataset.payload).textContent);
    inflate(meta.index).then(function (idx) {
      new Explorer(el, meta, idx, fragment());
    }).catch(function (err) {
      el.dataset.error = String(err);
      el.textContent = 'The tree view could not be drawn: ' + err;
    });
  });
})();
