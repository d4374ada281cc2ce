#!/usr/bin/env node
// Validate glTF/GLB files with the Khronos glTF-Validator and print one JSON report per file.
// Usage: node validate.js FILE... ; prints a JSON array of
//   {file, numErrors, numWarnings, numInfos, numHints, messages: [{code, severity, pointer, message}]}
// Exit code: 0 if every file has 0 errors and 0 warnings, 1 otherwise, 2 on usage errors.
'use strict';
const fs = require('fs');
const path = require('path');
const validator = require('gltf-validator');

const SEVERITY = ['error', 'warning', 'info', 'hint'];

async function validateFile(file) {
  const dir = path.dirname(file);
  const bytes = new Uint8Array(fs.readFileSync(file));
  const report = await validator.validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 1000,
    externalResourceFunction: (uri) =>
      new Promise((resolve, reject) => {
        const target = path.resolve(dir, decodeURIComponent(uri));
        fs.readFile(target, (err, data) => (err ? reject(err.toString()) : resolve(new Uint8Array(data))));
      }),
  });
  const issues = report.issues;
  return {
    file,
    numErrors: issues.numErrors,
    numWarnings: issues.numWarnings,
    numInfos: issues.numInfos,
    numHints: issues.numHints,
    messages: issues.messages.map((m) => ({
      code: m.code,
      severity: SEVERITY[m.severity] || String(m.severity),
      pointer: m.pointer || null,
      message: m.message,
    })),
  };
}

async function main() {
  const files = process.argv.slice(2);
  if (files.length === 0) {
    process.stderr.write('usage: node validate.js FILE...\n');
    process.exit(2);
  }
  const reports = [];
  for (const f of files) {
    try {
      reports.push(await validateFile(f));
    } catch (err) {
      reports.push({ file: f, numErrors: 1, numWarnings: 0, numInfos: 0, numHints: 0,
        messages: [{ code: 'VALIDATOR_FAILED', severity: 'error', pointer: null, message: String(err) }] });
    }
  }
  process.stdout.write(JSON.stringify(reports, null, 1) + '\n');
  process.exit(reports.every((r) => r.numErrors === 0 && r.numWarnings === 0) ? 0 : 1);
}

main();
