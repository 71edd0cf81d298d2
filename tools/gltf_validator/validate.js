#!/usr/bin/env node
// Runs the Khronos glTF-Validator on each glTF binary named on the command line and prints one
// JSON object per file: its counts of errors, warnings, infos and hints, its info block (vertex,
// animation and morph-target counts) and its first messages. Exit 0 when no file has an error or
// a warning, 1 when one has, 2 when a file cannot be read or the validator cannot be loaded.
'use strict';
const fs = require('fs');
const path = require('path');

let validator;
try {
  validator = require(path.join(__dirname, 'node_modules', 'gltf-validator'));
} catch (e) {
  console.error(`validate.js: the glTF validator is not installed (npm ci in ${__dirname}): ${e.message}`);
  process.exit(2);
}
const files = process.argv.slice(2);
if (files.length === 0) {
  console.error('usage: validate.js FILE.glb...');
  process.exit(2);
}

(async () => {
  let worst = 0;
  for (const file of files) {
    let bytes;
    try {
      bytes = new Uint8Array(fs.readFileSync(file));
    } catch (e) {
      console.error(`validate.js: ${file}: ${e.message}`);
      process.exit(2);
    }
    const report = await validator.validateBytes(bytes, {maxIssues: 50});
    const issues = report.issues;
    console.log(JSON.stringify({
      file,
      validator: report.validatorVersion,
      errors: issues.numErrors,
      warnings: issues.numWarnings,
      infos: issues.numInfos,
      hints: issues.numHints,
      info: report.info || null,
      messages: issues.messages.slice(0, 10),
    }));
    if (issues.numErrors > 0 || issues.numWarnings > 0) worst = 1;
  }
  process.exit(worst);
})().catch((e) => {
  console.error(`validate.js: ${e.message || e}`);
  process.exit(2);
});
