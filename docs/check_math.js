// Typeset TeX with MathJax 3's own TeX input (the parser the site loads), headless.
//
//   node docs/check_math.js < equations.json
//
// stdin: a JSON array of [where, tex, display]; prints one line per equation MathJax
// rejects and exits 1 if there is any. Needs the npm package mathjax-full@3 where node
// finds it (`npm install mathjax-full@3`, or NODE_PATH=<dir>/node_modules);
// tests/test_docs.py runs it on the built site when it can, and skips otherwise.
const {mathjax} = require("mathjax-full/js/mathjax.js");
const {TeX} = require("mathjax-full/js/input/tex.js");
const {SVG} = require("mathjax-full/js/output/svg.js");
const {liteAdaptor} = require("mathjax-full/js/adaptors/liteAdaptor.js");
const {RegisterHTMLHandler} = require("mathjax-full/js/handlers/html.js");
const {AllPackages} = require("mathjax-full/js/input/tex/AllPackages.js");

const adaptor = liteAdaptor();
RegisterHTMLHandler(adaptor);
const doc = mathjax.document("", {
  InputJax: new TeX({packages: AllPackages}),
  OutputJax: new SVG(),
});
const items = JSON.parse(require("fs").readFileSync(0, "utf8"));
let bad = 0;
for (const [where, tex, display] of items) {
  const out = adaptor.outerHTML(doc.convert(tex, {display}));
  const error = out.match(/data-mjx-error="([^"]*)"/);
  if (error || out.includes("<merror")) {
    bad++;
    console.log(`${where}: ${error ? error[1] : "error"}: ${tex.trim().slice(0, 160)}`);
  }
}
console.log(`${items.length} equations, ${bad} rejected by MathJax`);
process.exit(bad ? 1 : 0);
