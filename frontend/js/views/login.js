// Sign in with email and password.
import { signIn } from "../api.js";
import { errorBox, field, h, mount } from "../dom.js";

export async function loginView(main) {
  const email = h("input", { type: "email", name: "email", autocomplete: "username", required: true });
  const password = h("input", { type: "password", name: "password", autocomplete: "current-password", required: true });
  const message = h("div", { "aria-live": "assertive" });
  const submit = h("button", { type: "submit" }, "Sign in");
  const form = h("form", { class: "card", "aria-labelledby": "login-title" },
    h("h1", { id: "login-title" }, "Sign in to XC Ski Lab"),
    field("Email", email).wrap,
    field("Password", password).wrap,
    message,
    submit);
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    if (!form.reportValidity()) return;
    submit.disabled = true;
    mount(message);
    try {
      await signIn(email.value.trim(), password.value);
      window.dispatchEvent(new Event("xcski:signed-in"));
    } catch (err) {
      mount(message, errorBox(err.message));
      submit.disabled = false;
      password.select();
    }
  });
  mount(main, h("div", { class: "login" }, form,
    h("p", { class: "muted small" }, "Your sign-in lasts until you close this tab or press Sign out.")));
  email.focus();
}
