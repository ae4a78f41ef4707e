// @ts-check
// Minimal RFC-4180 CSV parser for the telemetry download (quoted fields, "" escapes).  The
// server's headers carry their unit in brackets ("distance [px]", "speed [µm/s]", "t [s]");
// rows are keyed by the name alone ("distance"), and `parseCsvTable` also gives the units.

/** "distance [px]" → ["distance", "px"]; a header without brackets has no unit (""). */
export function splitHeader(header) {
  const m = /^(.*?)\s*\[([^\]]*)\]\s*$/.exec(header);
  return m ? [m[1], m[2]] : [header.trim(), ""];
}

/** Rows keyed by column name (units stripped) and the units by name: { rows, units }. */
export function parseCsvTable(text) {
  const [header = [], ...body] = parseRecords(text);
  const split = header.map(splitHeader);
  const units = Object.fromEntries(split);
  const names = split.map(([name]) => name);
  const rows = body.map((r) => Object.fromEntries(names.map((h, i) => [h, r[i] ?? ""])));
  return { rows, units };
}

/** Rows keyed by column name, units stripped ("distance [px]" → "distance"). */
export function parseCsv(text) {
  return parseCsvTable(text).rows;
}

function parseRecords(text) {
  const rows = [];
  let row = [];
  let field = "";
  let quoted = false;
  for (let i = 0; i < text.length; i++) {
    const c = text[i];
    if (quoted) {
      if (c === '"' && text[i + 1] === '"') {
        field += '"';
        i++;
      } else if (c === '"') quoted = false;
      else field += c;
    } else if (c === '"') quoted = true;
    else if (c === ",") {
      row.push(field);
      field = "";
    } else if (c === "\n" || c === "\r") {
      if (c === "\r" && text[i + 1] === "\n") i++;
      row.push(field);
      rows.push(row);
      row = [];
      field = "";
    } else field += c;
  }
  if (field || row.length) {
    row.push(field);
    rows.push(row);
  }
  return rows;
}

export const num = (v) => (v === "" || v === undefined ? null : Number(v));
