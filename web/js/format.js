// Numbers written the way the engine writes them, so that the page's messages read like its own.

// C's printf("%.<precision>g"): shortest of fixed or exponent form, trailing zeros dropped.
export function formatG(x, precision = 6) {
  if (!Number.isFinite(x)) return String(x);
  if (x === 0) return "0";
  const [mantissa, expText] = x.toExponential(precision - 1).split("e");
  const exp = Number(expText);
  const trim = (s) => (s.includes(".") ? s.replace(/0+$/, "").replace(/\.$/, "") : s);
  if (exp < -4 || exp >= precision) {
    const sign = exp < 0 ? "-" : "+";
    return `${trim(mantissa)}e${sign}${String(Math.abs(exp)).padStart(2, "0")}`;
  }
  return trim(x.toFixed(Math.max(0, precision - 1 - exp)));
}

// A JSON value as the engine's JSON library prints it (numbers as integers or %1.15g).
export function engineJson(value) {
  if (typeof value === "number") {
    if (Number.isInteger(value) && Math.abs(value) <= 2147483647) return String(value);
    const short = formatG(value, 15);
    return Number(short) === value ? short : formatG(value, 17);
  }
  if (Array.isArray(value)) return `[${value.map(engineJson).join(",")}]`;
  return JSON.stringify(value);
}

// The engine cuts a value it quotes at 60 characters.
export function quoted(value) {
  const text = engineJson(value);
  return text.length > 60 ? `${text.slice(0, 57)}...` : text;
}

// Tick and legend numbers: a few significant digits.
export function short(x) {
  return formatG(x, 4);
}
