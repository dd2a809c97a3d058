// A copy button on every code block of the book (the compendium's own few lines, MIT, instead of
// a dependency). Works over http and from file:// (falls back to a hidden text area there).
document.addEventListener("DOMContentLoaded", () => {
  for (const block of document.querySelectorAll("div.highlight")) {
    const pre = block.querySelector("pre");
    if (!pre) continue;
    const button = document.createElement("button");
    button.className = "imulib-copy";
    button.type = "button";
    button.title = "Copy to clipboard";
    button.textContent = "copy";
    button.addEventListener("click", async () => {
      const text = pre.innerText.replace(/\n$/, "");
      try {
        await navigator.clipboard.writeText(text);
      } catch (err) {
        const area = document.createElement("textarea");
        area.value = text;
        document.body.appendChild(area);
        area.select();
        document.execCommand("copy");
        area.remove();
      }
      button.textContent = "copied";
      setTimeout(() => { button.textContent = "copy"; }, 1500);
    });
    block.style.position = "relative";
    block.appendChild(button);
  }
});
