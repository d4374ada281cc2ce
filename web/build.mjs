// Bundle web/src/index.js (and three.js from node_modules, pinned by package-lock.json) into one ES module:
// src/quatrig/web/static/player.js.  `npm ci && npm run build` (or `python -m quatrig.web.build`).
import { build } from 'esbuild';
import { mkdirSync, readFileSync, statSync, writeFileSync } from 'node:fs';
import { dirname, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';
import { gzipSync } from 'node:zlib';

const here = dirname(fileURLToPath(import.meta.url));
const out = resolve(process.argv[2] || resolve(here, '..', 'src', 'quatrig', 'web', 'static', 'player.js'));
const pkg = JSON.parse(readFileSync(resolve(here, 'node_modules', 'three', 'package.json'), 'utf8'));
mkdirSync(dirname(out), { recursive: true });

const result = await build({
  entryPoints: [resolve(here, 'src', 'index.js')],
  bundle: true,
  format: 'esm',
  minify: true,
  target: ['es2020'],
  legalComments: 'eof',
  write: false,
  define: { __THREE_VERSION__: JSON.stringify(pkg.version) },
  banner: { js: `/* quatrig player (three.js ${pkg.version}); built from web/ by esbuild */` },
  logLevel: 'warning',
});
let text = result.outputFiles[0].text;
// The bundle is inlined into <script type="module"> elements: no "</script" or "<!--" may appear in it.
text = text.replace(/<\/script/gi, '<\\/script');
if (/<!--|<script/i.test(text)) {
  console.error('player bundle contains "<!--" or "<script": it cannot be inlined in HTML');
  process.exit(1);
}
writeFileSync(out, text);
const raw = statSync(out).size;
const gz = gzipSync(Buffer.from(text)).length;
console.log(`${out}: ${(raw / 1024).toFixed(0)} KB, ${(gz / 1024).toFixed(0)} KB gzipped (three ${pkg.version})`);
