// Sorting and filtering of the leaderboard tables; no dependencies, works from the file system.
"use strict";

function cellValue(row, index) {
  const cell = row.cells[index];
  const raw = cell.dataset.value !== undefined ? cell.dataset.value : cell.textContent.trim();
  const number = parseFloat(raw);
  return Number.isNaN(number) ? raw.toLowerCase() : number;
}

function sortTable(table, index, header) {
  const body = table.tBodies[0];
  const rows = Array.from(body.rows);
  const ascending = header.getAttribute("aria-sort") !== "ascending";
  rows.sort((a, b) => {
    const x = cellValue(a, index);
    const y = cellValue(b, index);
    const missing = (v) => v === "" || v === "-" || (typeof v === "number" && !Number.isFinite(v));
    if (missing(x) !== missing(y)) return missing(x) ? 1 : -1;
    if (x < y) return ascending ? -1 : 1;
    if (x > y) return ascending ? 1 : -1;
    return 0;
  });
  for (const h of table.tHead.rows[0].cells) h.removeAttribute("aria-sort");
  header.setAttribute("aria-sort", ascending ? "ascending" : "descending");
  for (const row of rows) body.appendChild(row);
}

function filterTable(table, text, showPublished) {
  const needle = text.trim().toLowerCase();
  for (const row of table.tBodies[0].rows) {
    const published = row.dataset.source === "published";
    const match = row.textContent.toLowerCase().includes(needle);
    row.hidden = !match || (published && !showPublished);
  }
}

document.addEventListener("DOMContentLoaded", () => {
  for (const table of document.querySelectorAll("table.leaderboard")) {
    Array.from(table.tHead.rows[0].cells).forEach((header, index) => {
      header.addEventListener("click", () => sortTable(table, index, header));
    });
    const panel = document.getElementById(table.dataset.filter);
    if (panel) {
      const input = panel.querySelector("input[type=search]");
      const box = panel.querySelector("input.published");
      const more = panel.querySelector("input.more");
      const update = () => filterTable(table, input.value, box.checked);
      input.addEventListener("input", update);
      box.addEventListener("change", update);
      // the columns beyond the ranking and the robustness tests (performance criteria, provenance)
      more.addEventListener("change", () => table.classList.toggle("show-more", more.checked));
    }
  }
});
