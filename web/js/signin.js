// Sign in (login and password, or the roster's one-time code the first time) and sign out.
import * as api from "./api.js";
import { $ } from "./state.js";

// The sign-in form; `signedIn(name)` opens the lab once the service took it.
export function showSignIn(signedIn) {
  const asked = new URLSearchParams(location.search);
  if (asked.get("course")) $("signin-course").value = asked.get("course");
  if (asked.get("login")) $("signin-login").value = asked.get("login");
  $("signin").hidden = false;
  (asked.get("login") ? $("signin-password") : $("signin-login")).focus();
  $("signin-form").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const course = $("signin-course").value.trim();
    const login = $("signin-login").value.trim();
    const password = $("signin-password").value;
    const code = $("signin-code").value.trim();
    try {
      const s = code
        ? await api.signInWithCode(course, login, code, password)
        : await api.signIn(course, login, password);
      $("signin-password").value = $("signin-code").value = "";
      $("signin").hidden = true;
      await signedIn(s.name);
    } catch (e) {
      const first = e.body?.errors?.[0];
      $("signin-error").textContent = first ? `${first.field}: ${first.message}` : e.message;
    }
  });
}

export async function signOut() {
  try {
    await api.signOut();
  } finally {
    location.assign("/");
  }
}
