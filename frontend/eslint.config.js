// ESLint (flat config) for the dashboard's ES modules and their node unit tests.
// Run from the repository root by frontend/lint.sh (`make lint`), so the globs are relative to it.
import js from "@eslint/js";
import globals from "globals";

export default [
  js.configs.recommended,
  {
    languageOptions: { ecmaVersion: 2022, sourceType: "module" },
    linterOptions: { reportUnusedDisableDirectives: "error" },
    // `const { op, t, ...server } = msg` names the keys it drops on purpose.
    rules: { "no-unused-vars": ["error", { ignoreRestSiblings: true }] },
  },
  {
    files: ["frontend/js/**/*.js"],
    languageOptions: { globals: { ...globals.browser } },
  },
  {
    files: ["tests/frontend/js/**/*.mjs"],
    languageOptions: { globals: { ...globals.node } },
  },
  {
    files: ["frontend/eslint.config.js"],
    languageOptions: { globals: { ...globals.node } },
  },
];
